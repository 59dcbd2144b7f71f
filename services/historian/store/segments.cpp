#include "store/segments.hpp"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>

namespace cstr::historian {

namespace fs = std::filesystem;

namespace {
struct Parts {
  fs::path dir;
  std::string stem;
};
Parts split(const std::string& active) {
  const fs::path p(active);
  return {p.has_parent_path() ? p.parent_path() : fs::path("."), p.stem().string()};
}
// Index of a sealed segment file name "<stem>.<digits>.db", or -1.
int64_t indexOf(const std::string& name, const std::string& stem) {
  if (name.size() <= stem.size() + 4 || name.compare(0, stem.size() + 1, stem + ".") != 0 ||
      name.compare(name.size() - 3, 3, ".db") != 0)
    return -1;
  const std::string digits = name.substr(stem.size() + 1, name.size() - stem.size() - 4);
  if (digits.empty() ||
      !std::all_of(digits.begin(), digits.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)); }))
    return -1;
  return std::stoll(digits);
}
}  // namespace

std::string segmentPath(const std::string& active, int64_t index) {
  const auto [dir, stem] = split(active);
  char buf[32];
  std::snprintf(buf, sizeof buf, ".%06lld.db", static_cast<long long>(index));
  return (dir / (stem + buf)).string();
}

std::vector<std::string> sealedSegments(const std::string& active) {
  const auto [dir, stem] = split(active);
  std::vector<std::pair<int64_t, std::string>> found;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (!e.is_regular_file()) continue;
    const int64_t i = indexOf(e.path().filename().string(), stem);
    if (i >= 0) found.emplace_back(i, e.path().string());
  }
  std::sort(found.begin(), found.end());
  std::vector<std::string> out;
  for (auto& [i, p] : found) out.push_back(std::move(p));
  return out;
}

std::vector<std::string> allSegments(const std::string& active) {
  auto out = sealedSegments(active);
  std::error_code ec;
  if (fs::exists(active, ec)) out.push_back(active);
  return out;
}

std::vector<std::string> applyRetention(const std::string& active, const RetentionPolicy& p) {
  std::vector<std::string> removed;
  if (!p.enabled()) return removed;
  auto sealed = sealedSegments(active);
  const auto now = fs::file_time_type::clock::now();
  std::size_t keep_from = 0;  // index into sealed of the oldest segment kept
  if (p.keep_segments > 0 && sealed.size() > static_cast<std::size_t>(p.keep_segments))
    keep_from = sealed.size() - static_cast<std::size_t>(p.keep_segments);
  for (std::size_t i = 0; i < sealed.size(); ++i) {
    std::error_code ec;
    bool drop = i < keep_from;
    if (!drop && p.keep_days > 0) {
      const auto age = now - fs::last_write_time(sealed[i], ec);
      drop = !ec && std::chrono::duration<double, std::ratio<86400>>(age).count() > p.keep_days;
    }
    if (drop && fs::remove(sealed[i], ec)) removed.push_back(sealed[i]);
  }
  return removed;
}

}  // namespace cstr::historian
