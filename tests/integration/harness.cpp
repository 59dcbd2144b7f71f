#include "harness.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <fstream>
#include <sstream>
#include <thread>

namespace cstr::test {

int uniqueDomain() {
  static std::atomic<int> counter{0};
  return static_cast<int>((getpid() * 7 + counter++) % 200) + 20;
}

void cleanSharedMemory() {
  // Ignore the result: the tool is absent on some machines, and nothing may be stale.
  [[maybe_unused]] int rc = std::system("fastdds shm clean >/dev/null 2>&1");
}

std::string bin(const std::string& name) {
  // CSTR_TEST_BIN_DIR runs the same tests against other executables (e.g. the last release's),
  // to show that a test fails on the defect it is there for.
  const char* dir = std::getenv("CSTR_TEST_BIN_DIR");
  return std::string(dir != nullptr && *dir != 0 ? dir : CSTR_BIN_DIR) + "/" + name;
}

std::string tempDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = info ? std::string(info->test_suite_name()) + "." + info->name() : "test";
  for (auto& c : name)
    if (c == '/') c = '_';
  auto dir = std::filesystem::temp_directory_path() / ("cstr-" + std::to_string(getpid()) + "-" + name);
  std::filesystem::create_directories(dir);
  return dir.string();
}

namespace {
pid_t spawn(const std::string& path, const std::vector<std::string>& args, int out_fd, int err_fd) {
  std::vector<char*> argv;
  argv.push_back(const_cast<char*>(path.c_str()));
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    dup2(out_fd, 1);
    dup2(err_fd, 2);
    setpgid(0, 0);
    execv(path.c_str(), argv.data());
    _exit(127);
  }
  return pid;
}
std::string slurp(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}
}  // namespace

Process::Process(const std::string& name, std::vector<std::string> args) {
  static std::atomic<int> n{0};
  log_path_ = tempDir() + "/" + name + "-" + std::to_string(n++) + ".log";
  const int fd = open(log_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_ = spawn(bin(name), args, fd, fd);
  close(fd);
  if (pid_ < 0) throw std::runtime_error("fork failed for " + name);
}

Process::Process(Process&& o) noexcept
    : pid_(o.pid_), status_(o.status_), reaped_(o.reaped_), log_path_(std::move(o.log_path_)) {
  o.pid_ = -1;
}

Process::~Process() {
  if (pid_ > 0 && !reaped_) {
    ::kill(pid_, SIGKILL);
    waitpid(pid_, &status_, 0);
  }
}

bool Process::running() {
  if (pid_ <= 0 || reaped_) return false;
  if (waitpid(pid_, &status_, WNOHANG) == pid_) {
    reaped_ = true;
    return false;
  }
  return true;
}

int Process::wait(std::chrono::milliseconds timeout) {
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (running()) {
    if (std::chrono::steady_clock::now() > until) return -1;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return WIFEXITED(status_) ? WEXITSTATUS(status_) : 128 + WTERMSIG(status_);
}

int Process::stop(std::chrono::milliseconds timeout) {
  if (!running()) return WIFEXITED(status_) ? WEXITSTATUS(status_) : 128 + WTERMSIG(status_);
  ::kill(pid_, SIGTERM);
  const int rc = wait(timeout);
  if (rc >= 0) return rc;
  kill9();
  return 128 + SIGKILL;
}

void Process::kill9() {
  if (!running()) return;
  ::kill(pid_, SIGKILL);
  waitpid(pid_, &status_, 0);
  reaped_ = true;
}

std::string Process::log() const { return slurp(log_path_); }

RunResult run(const std::string& name, const std::vector<std::string>& args, std::chrono::milliseconds timeout) {
  static std::atomic<int> n{0};
  const std::string base = tempDir() + "/run-" + name + "-" + std::to_string(n++);
  const int out = open((base + ".out").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  const int err = open((base + ".err").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  const pid_t pid = spawn(bin(name), args, out, err);
  close(out);
  close(err);
  RunResult r;
  const auto until = std::chrono::steady_clock::now() + timeout;
  int status = 0;
  while (true) {
    if (waitpid(pid, &status, WNOHANG) == pid) break;
    if (std::chrono::steady_clock::now() > until) {
      ::kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  r.output = slurp(base + ".out");
  r.error = slurp(base + ".err");
  return r;
}

bool waitFor(const std::function<bool()>& cond, std::chrono::milliseconds timeout) {
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (!cond()) {
    if (std::chrono::steady_clock::now() > until) return cond();
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return true;
}

HostLoad::HostLoad(int hogs) {
  for (int i = 0; i < hogs; ++i) {
    const int null_fd = open("/dev/null", O_WRONLY);
    const pid_t pid = spawn("/bin/sh", {"-c", "while :; do :; done"}, null_fd, null_fd);
    close(null_fd);
    if (pid > 0) pids_.push_back(pid);
  }
}

HostLoad::~HostLoad() {
  for (pid_t p : pids_) ::kill(p, SIGKILL);
  for (pid_t p : pids_) waitpid(p, nullptr, 0);
}

namespace {
// CSTR_TEST_HOGS=N keeps N busy loops running for the whole test binary: ctest's load.* entry
// runs the failover and supervisor scenarios that way (tests/integration/CMakeLists.txt).
class HogsFromEnvironment : public ::testing::Environment {
 public:
  void SetUp() override {
    const char* n = std::getenv("CSTR_TEST_HOGS");
    if (n != nullptr && std::atoi(n) > 0) load_ = std::make_unique<HostLoad>(std::atoi(n));
  }
  void TearDown() override { load_.reset(); }

 private:
  std::unique_ptr<HostLoad> load_;
};
[[maybe_unused]] auto* const g_hogs = ::testing::AddGlobalTestEnvironment(new HogsFromEnvironment);
}  // namespace

std::vector<std::string> ServiceFixture::args(std::vector<std::string> extra, const std::string& log_level) const {
  std::vector<std::string> a{"--domain", d()};
  if (!log_level.empty()) a.insert(a.end(), {"--log-level", log_level});
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}

std::vector<std::string> ServiceFixture::on(int domain, std::vector<std::string> extra) {
  std::vector<std::string> a{"--domain", std::to_string(domain)};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}

}  // namespace cstr::test
