// cstr-historian: durable recording of every topic into SQLite, hash-chain verification, replay
// over DDS, CSV and MCAP export and audit reports. docs/historian.md.
#include <spdlog/spdlog.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <cstdlib>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "audit/audit_report.hpp"
#include "bench.hpp"
#include "cstr/tooling/cli.hpp"
#include "cstr/tooling/service.hpp"
#include "cstr/tooling/telemetry.hpp"
#include "cstr/validation.hpp"
#include "cstr/version.hpp"
#include "store/database.hpp"
#include "audit/exporter.hpp"
#include "audit/mcap_export.hpp"
#include "dds/recorder.hpp"
#include "dds/replayer.hpp"
#include "store/schema.hpp"
#include "store/segments.hpp"
#include "store/verify.hpp"
#include "cstr/number_text.hpp"

namespace {

using cstr::fixed;
using cstr::tooling::ExitCode;
namespace h = cstr::historian;

int code(ExitCode c) { return static_cast<int>(c); }

/// What every subcommand prints when it has done its job: one JSON document with --json, else one
/// sentence for people, on stdout, or on stderr where stdout holds the data (schema, --csv -).
void printOutcome(bool as_json, const nlohmann::json& doc, const std::string& sentence, bool stdout_is_data = false) {
  if (as_json) std::cout << doc.dump() << std::endl;
  else (stdout_is_data ? std::cerr : std::cout) << sentence << std::endl;
}

/// "N rows, source time A to B": how many of what were written, over which span of `clock`.
std::string countAndSpan(uint64_t n, const std::string& what, const std::string& clock, int64_t first_ns,
                         int64_t last_ns) {
  if (n == 0) return "no " + what + " (none in the window)";
  return std::to_string(n) + " " + what + ", " + clock + " " + h::isoUtc(first_ns) + " to " + h::isoUtc(last_ns);
}

std::string recordSentence(const h::RecorderSummary& s, const std::string& db) {
  std::ostringstream os;
  os << "recorded " << s.samples << " samples into " << db << ": " << s.lost << " lost, " << s.gaps
     << " gap(s) in the writers' sequences, " << s.duplicates << " duplicates dropped, " << s.store.commits
     << " commits (the longest " << fixed(s.store.max_commit_ms, 1) << " ms)";
  if (s.store.rotations > 0) os << ", " << s.store.rotations << " segment rotation(s)";
  if (s.store.holds > 0)
    os << "; the disk refused writes " << s.store.holds << " time(s): " << s.left_out << " samples left out, "
       << s.store.unwritten_rows << " held rows never written";
  return os.str();
}

nlohmann::json recordDoc(const h::RecorderSummary& s) {
  return {{"samples", s.samples},
          {"duplicates", s.duplicates},
          {"gaps", s.gaps},
          {"lost", s.lost},
          {"commits", s.store.commits},
          {"max_commit_ms", s.store.max_commit_ms},
          {"rotations", s.store.rotations},
          {"disk_refusals", s.store.holds},
          {"left_out", s.left_out},
          {"unwritten_rows", s.store.unwritten_rows}};
}

std::vector<std::string> filesOf(const std::string& db, bool all_segments) {
  if (!all_segments) return {db};
  auto files = h::allSegments(db);
  if (files.empty()) throw h::DatabaseError(db + ": no such file and no sealed segment of it");
  return files;
}

std::set<std::string> loopSet(const std::vector<std::string>& loops) {
  std::set<std::string> out;
  for (const auto& l : loops) {
    cstr::tooling::validateLoopId(l);
    out.insert(l);
  }
  return out;
}

h::Table parseTopic(const std::string& name) {
  if (auto t = h::tableByTopic(name)) return *t;
  if (auto t = h::tableByName(name)) return *t;
  std::string allowed;
  for (const auto& t : h::allTables()) allowed += (allowed.empty() ? "" : ", ") + std::string(t.name);
  throw cstr::ParameterError("topic '" + name + "' is unknown; allowed: " + allowed);
}

struct Common {
  std::string db;
  bool all_segments = false;
  std::string from, to;
  std::vector<std::string> loops;
};

void addDbOption(CLI::App* sub, Common& c, bool must_exist) {
  auto* o = sub->add_option("--db", c.db, "Historian database file")->required();
  if (must_exist) o->check(CLI::ExistingFile);
}
void addReadOptions(CLI::App* sub, Common& c) {
  addDbOption(sub, c, true);
  sub->add_flag("--all-segments", c.all_segments,
                "Also read the rotated segments of --db (<stem>.NNNNNN.db), oldest first");
  sub->add_option(
      "--from", c.from,
      "Window start: ISO-8601 UTC (2025-03-01T12:00:00Z), +S after the first or -S before the last recorded measurement");
  sub->add_option("--to", c.to, "Window end (same forms)");
  sub->add_option("--loop", c.loops, "Loop id(s) (repeatable or comma-separated; default: every loop)")->delimiter(',');
}

const char* typeName(h::ColumnType t) {
  return t == h::ColumnType::Integer ? "INTEGER"
         : t == h::ColumnType::Real  ? "REAL"
         : t == h::ColumnType::Text  ? "TEXT"
                                     : "BLOB";
}

void printSchemaMarkdown() {
  for (const auto& t : h::allTables()) {
    std::cout << "#### `" << t.name << "`" << (t.topic.empty() ? "" : " (topic `" + std::string(t.topic) + "`)") << ": "
              << t.doc << "\n\n| column | type | meaning |\n|---|---|---|\n| rid | INTEGER | record id: "
              << "global, contiguous over all tables and segments; the chain's order |\n";
    for (const auto& c : t.columns) {
      std::string doc(c.doc);  // a '|' would end the Markdown cell
      for (std::size_t i = doc.find('|'); i != std::string::npos; i = doc.find('|', i + 2)) doc.insert(i, "\\");
      std::cout << "| " << c.name << " | " << typeName(c.type) << " | " << doc << " |\n";
    }
    std::cout << "| hash | BLOB | SHA-256 chain value of this row (32 bytes) |\n\n";
  }
}

nlohmann::json schemaDoc() {
  nlohmann::json tables = nlohmann::json::array();
  for (const auto& t : h::allTables()) {
    nlohmann::json columns = nlohmann::json::array();
    for (const auto& c : t.columns)
      columns.push_back({{"name", std::string(c.name)}, {"type", typeName(c.type)}, {"doc", std::string(c.doc)}});
    tables.push_back({{"name", std::string(t.name)},
                      {"topic", t.topic.empty() ? nlohmann::json() : nlohmann::json(std::string(t.topic))},
                      {"doc", std::string(t.doc)},
                      {"columns", columns}});
  }
  return {{"version", h::kSchemaVersion}, {"application_id", h::kApplicationId}, {"tables", tables}};
}

/// What every subcommand shares: the log level of those without service options, --json, and the
/// command line as typed (the audit report quotes it).
struct Shared {
  std::string log_level = "info";
  bool as_json = false;
  std::vector<std::string> argv;
};
constexpr const char* kJsonHelp = "Print the outcome as one JSON document instead of a sentence";

/// Each subcommand: `declare` binds its options (to members: a command must not move after it),
/// `run` does its job once CLI11 has parsed them and returns the exit code.
struct RecordCommand {
  CLI::App* sub = nullptr;
  cstr::tooling::ServiceOptions so;
  cstr::tooling::TelemetryOptions to;
  Common c;
  h::RecorderConfig cfg;
  std::string sync = "normal";
  std::string name = "historian";
  double rotate_mb = 0.0;
  std::size_t batch_rows = cfg.store.max_batch_rows;
  int commit_ms = static_cast<int>(cfg.store.max_commit_latency.count());
  double hold_mb = static_cast<double>(cfg.store.hold_max_bytes) / 1048576.0;
  int hold_s = static_cast<int>(cfg.store.hold_max_age.count());

  void declare(CLI::App& app, Shared& s) {
    sub = app.add_subcommand("record", "Subscribe to every topic of every loop and store each sample");
    cstr::tooling::addServiceOptions(*sub, so);
    cstr::tooling::addTelemetryOptions(*sub, to);
    addDbOption(sub, c, false);
    sub->add_option("--name", name, "Participant / event source name")->capture_default_str();
    sub->add_option("--synchronous", sync,
                    "SQLite synchronous level: normal (durable across kill -9) or full (also "
                    "across power loss, slower)")
        ->check(CLI::IsMember({"normal", "full"}))
        ->capture_default_str();
    sub->add_option("--batch-rows", batch_rows, "Commit at least every this many rows")->capture_default_str();
    sub->add_option("--commit-ms", commit_ms, "Commit latency bound [wall ms]: no sample waits longer uncommitted")
        ->capture_default_str();
    sub->add_option("--hold-mb", hold_mb,
                    "While the disk refuses writes (full, read-only): hold at most this much of the record in memory "
                    "[MB]; beyond it samples are left out and recorded as an outage gap")
        ->capture_default_str();
    sub->add_option("--hold-seconds", hold_s, "... and at most this long [wall s]")->capture_default_str();
    sub->add_option("--rotate-size", rotate_mb, "Seal the file and start a new segment at this size [MB] (0 = never)")
        ->capture_default_str();
    sub->add_flag("--rotate-daily", cfg.store.rotate_daily,
                  "Seal the file and start a new segment at each UTC midnight");
    sub->add_option("--retain-segments", cfg.store.retention.keep_segments,
                    "Keep at most this many sealed segments (0 = all)")
        ->capture_default_str();
    sub->add_option("--retain-days", cfg.store.retention.keep_days,
                    "Delete sealed segments older than this [days] (0 = never)")
        ->capture_default_str();
    sub->add_option("--period", cfg.period, "Plant sample period [model min] (command reader deadline, as the plant's)")
        ->capture_default_str();
    sub->add_option("--time-scale", cfg.time_scale, "Model minutes per wall second (as the plant's)")
        ->capture_default_str();
    sub->add_option("--deadline-periods", cfg.deadline_periods,
                    "Command deadline and lease in periods (as the plant's)")
        ->capture_default_str();
    // Wall seconds, named so: --duration is model minutes in the plant.
    sub->add_option("--seconds", cfg.duration_s, "Stop after this many wall seconds (0 = until SIGINT/SIGTERM)")
        ->capture_default_str();
    sub->add_option("--anchor-interval", cfg.anchor_interval_s,
                    "Publish the chain head as an event this often [wall s]")
        ->capture_default_str();
    sub->add_option("--fault-stall-taker-after", cfg.fault_stall_taker_after_s,
                    "TEST FAULT, never on a real plant: after S wall seconds the thread that takes samples from DDS "
                    "blocks for good, as a Fast DDS call that never returns would (tests historian.stuck and the "
                    "bounded stop; 0 = off)")
        ->check(CLI::Range(0.0, 86400.0))
        ->capture_default_str();
    // One flag for every subcommand, as cstrctl's: only one subcommand is parsed.
    sub->add_flag("--json", s.as_json, kJsonHelp);
  }

  int run(const Shared& s) {
    cstr::tooling::installShutdownHandlers();
    cstr::tooling::checkSocketBuffers("cstr-historian");
    cstr::tooling::Telemetry telemetry(to, "cstr-historian");
    cfg.store.path = c.db;
    cfg.store.synchronous = sync == "full" ? h::Synchronous::Full : h::Synchronous::Normal;
    cfg.store.max_batch_rows = batch_rows;
    cfg.store.max_commit_latency = std::chrono::milliseconds(commit_ms);
    cstr::requireInRange("hold-mb [MB]", hold_mb, 1.0, 65536.0);
    cfg.store.hold_max_bytes = static_cast<std::size_t>(hold_mb * 1048576.0);
    cfg.store.hold_max_age = std::chrono::seconds(hold_s);
    cstr::requireNonNegative("rotate-size [MB]", rotate_mb);
    cfg.store.rotate_bytes = static_cast<uint64_t>(rotate_mb * 1024.0 * 1024.0);
    cstr::dds::ParticipantOptions po{so.domain, name, so.qos_file, so.security_dir};
    h::Recorder recorder(po, cfg);
    const auto r = recorder.run();
    printOutcome(s.as_json, recordDoc(r), recordSentence(r, c.db));
    if (r.dds_stuck) {  // the record is closed; the DDS teardown would wait for the stuck call for good
      spdlog::error("cstr-historian: exiting without the DDS teardown (a Fast DDS call did not return)");
      spdlog::shutdown();
      std::cout.flush();
      std::_Exit(code(ExitCode::Failure));
    }
    // Held rows the disk never took are lost: the run did not record what it received.
    return code(r.store.unwritten_rows > 0 ? ExitCode::Failure : ExitCode::Ok);
  }
};

struct VerifyCommand {
  CLI::App* sub = nullptr;
  Common c;
  std::size_t max_problems = 50;
  std::string expect_head;

  void declare(CLI::App& app, Shared& s) {
    sub = app.add_subcommand("verify", "Re-walk the hash chain; name the first altered, deleted or inserted row");
    cstr::tooling::addCommonOptions(*sub, s.log_level);
    addDbOption(sub, c, true);
    sub->add_flag("--all-segments", c.all_segments,
                  "Verify the rotated segments too, and that each continues the last");
    sub->add_flag("--json", s.as_json, kJsonHelp);
    sub->add_option("--max-problems", max_problems, "Problems listed at most per file")->capture_default_str();
    sub->add_option("--expect-head", expect_head,
                    "Anchor kept elsewhere: HEX (the chain head must equal it) or RID:HEX (row RID's chain hash)");
  }

  /// An anchor kept outside the database: HEX (the final head) or RID:HEX (the hash of row RID,
  /// e.g. from a historian.chain_head event). True when none is given.
  bool anchorMatches(const h::VerifyResult& r) const {
    if (expect_head.empty()) return true;
    const auto colon = expect_head.find(':');
    if (colon == std::string::npos) return !r.segments.empty() && r.segments.back().head_hex == expect_head;
    const std::string rid = expect_head.substr(0, colon);
    if (rid.empty() || rid.find_first_not_of("0123456789") != std::string::npos)
      throw cstr::ParameterError("expect-head = '" + expect_head + "': allowed HEX or RID:HEX");
    const auto at = h::storedHashAt(filesOf(c.db, c.all_segments), std::stoll(rid));
    return at && *at == expect_head.substr(colon + 1);
  }

  int run(const Shared& s) const {
    const auto r = h::verifyFiles(filesOf(c.db, c.all_segments), max_problems);
    const bool head_ok = anchorMatches(r);
    if (s.as_json) {
      auto j = r.toJson();
      if (!expect_head.empty()) j["expected_head_matches"] = head_ok;
      j["ok"] = r.ok() && head_ok;  // the document's verdict is the exit code's
      std::cout << j.dump(2) << std::endl;
    } else {
      // One verdict per run: an intact chain that misses the anchor is a failure, not an OK.
      std::string summary = r.summary();
      if (!head_ok && summary.rfind("OK: ", 0) == 0)
        std::cout << "FAILED: the chain does not match the anchor " << expect_head
                  << " (rows altered, removed or added since it was taken, or it is another record's); in itself "
                  << summary.substr(4);
      else std::cout << summary << (head_ok ? "" : "FAILED: the chain does not match the anchor " + expect_head + "\n");
    }
    return code(r.ok() && head_ok ? ExitCode::Ok : ExitCode::Failure);
  }
};

struct ReplayCommand {
  CLI::App* sub = nullptr;
  cstr::tooling::ServiceOptions so;
  Common c;
  h::ReplayConfig cfg;
  std::string rate = "1";
  std::vector<std::string> topics;
  std::string name = "historian-replay";

  void declare(CLI::App& app, Shared& s) {
    sub = app.add_subcommand("replay", "Republish a recorded window over DDS on another domain");
    cstr::tooling::addServiceOptions(*sub, so);
    sub->get_option("--domain")
        ->required()
        ->default_str("")  // no default to show: it must be given
        ->description("DDS domain to replay on (required; never the recorded one)");
    addReadOptions(sub, c);
    sub->add_option("--rate", rate, "Speed: 1 (recorded pace), k or kx (k times faster), max (as fast as possible)")
        ->capture_default_str();
    sub->add_option("--topic", topics,
                    "Topics to republish (repeatable or comma-separated; default: measurement, "
                    "command, setpoint, active_controller, controller_status, disturbance, event; "
                    "'all' adds tuning, request, reply)")
        ->delimiter(',');
    sub->add_option("--partition", cfg.partition, "Publish inside this DDS partition (watchers must join it)");
    sub->add_flag("--force", cfg.force,
                  "Allow the recorded domain (then only inside partition 'cstr-replay') and skip "
                  "the live-plant probe");
    sub->add_option("--probe", cfg.probe_s, "Seconds to look for a live plant on the domain before publishing")
        ->capture_default_str();
    sub->add_option("--wait-readers", cfg.wait_readers, "Wait for this many readers of the first topic before starting")
        ->capture_default_str();
    sub->add_option("--wait-timeout", cfg.wait_timeout_s, "Give up waiting for readers after this many seconds")
        ->capture_default_str();
    sub->add_flag("--original-timestamps", cfg.original_timestamps, "Publish with the recorded DDS source timestamps");
    sub->add_option("--name", name, "Participant name")->capture_default_str();
    sub->add_flag("--json", s.as_json, kJsonHelp);
  }

  /// --rate: 1, 2.5, 10x or max.
  void parseRate() {
    if (rate == "max") {
      cfg.max_rate = true;
      return;
    }
    std::string r = rate;
    if (!r.empty() && (r.back() == 'x' || r.back() == 'X')) r.pop_back();
    try {
      std::size_t used = 0;
      cfg.rate = std::stod(r, &used);
      if (used != r.size()) throw std::invalid_argument(r);
    } catch (const std::exception&) {
      throw cstr::ParameterError("rate = '" + rate + "' is not understood; allowed: 1, 2.5, 10x, max");
    }
  }

  /// --topic: the default set, 'all' DDS topics, or the named ones (each must be a DDS topic).
  void parseTopics() {
    if (topics.empty()) {
      cfg.tables = h::defaultReplayTables();
      return;
    }
    for (const auto& t : topics) {
      if (t == "all") {
        for (const auto& spec : h::allTables())
          if (!spec.topic.empty()) cfg.tables.push_back(spec.id);
        continue;
      }
      const auto tab = parseTopic(t);
      if (h::spec(tab).topic.empty()) throw cstr::ParameterError("'" + t + "' is not a DDS topic");
      cfg.tables.push_back(tab);
    }
  }

  int run(const Shared& s) {
    cstr::tooling::installShutdownHandlers();
    cfg.files = filesOf(c.db, c.all_segments);
    cfg.window = h::resolveWindow(c.from, c.to, cfg.files);
    cfg.loops = loopSet(c.loops);
    parseRate();
    parseTopics();
    cstr::dds::ParticipantOptions po{so.domain, name, so.qos_file, so.security_dir};
    const auto r = h::replay(po, cfg);
    printOutcome(s.as_json,
                 {{"published", r.published},
                  {"wall_s", r.wall_s},
                  {"recorded_s", r.recorded_s},
                  {"speed", r.speed()},
                  {"partition", r.partition}},
                 "replayed " + std::to_string(r.published) + " samples on domain " + std::to_string(so.domain) +
                     (r.partition.empty() ? "" : " in partition '" + r.partition + "'") + ": " +
                     fixed(r.recorded_s, 3) + " s of record in " + fixed(r.wall_s, 3) + " s (" + fixed(r.speed(), 2) +
                     " times the recorded pace)");
    return code(ExitCode::Ok);
  }
};

struct ExportCommand {
  CLI::App* sub = nullptr;
  Common c;
  std::string csv;
  std::string mcap;
  std::vector<std::string> topics;
  bool with_hash = false;
  bool overwrite = false;
  bool unverified = false;

  void declare(CLI::App& app, Shared& s) {
    sub = app.add_subcommand("export",
                             "Write a window of one topic (or historian table) as CSV, or of every "
                             "topic as MCAP");
    cstr::tooling::addCommonOptions(*sub, s.log_level);
    addReadOptions(sub, c);
    auto* csv_opt = sub->add_option("--csv", csv, "Output CSV file ('-' = standard output)");
    auto* mcap_opt = sub->add_option("--mcap", mcap, "Output MCAP file: every topic (or --topic ones) as a channel");
    csv_opt->excludes(mcap_opt);
    sub->add_option("--topic", topics,
                    "CSV: the topic or table (measurement, command, ..., gap, session, log); "
                    "MCAP: topics (repeatable or comma-separated; default: every topic)")
        ->delimiter(',');
    sub->add_flag("--with-hash", with_hash, "CSV: append each row's chain hash");
    sub->add_flag("--overwrite", overwrite, "Replace an existing output file");
    sub->add_flag("--unverified", unverified, "MCAP: export without verifying the hash chain first");
    sub->add_flag("--json", s.as_json, kJsonHelp);
  }

  /// Written next to the target and renamed at the end: a failed export leaves no half file.
  void writeFile(const std::string& option, const std::string& target, std::ios::openmode mode,
                 const std::function<void(std::ostream&)>& body) const {
    if (std::filesystem::exists(target) && !overwrite)
      throw cstr::ParameterError(option + " = '" + target + "' exists; use --overwrite to replace it");
    const std::string tmp = target + ".partial";
    try {
      std::ofstream out(tmp, mode);
      if (!out) throw cstr::ParameterError(option + " = '" + target + "' cannot be written");
      body(out);
    } catch (...) {
      std::filesystem::remove(tmp);
      throw;
    }
    std::filesystem::rename(tmp, target);
  }

  int run(const Shared& s) const {
    if (csv.empty() == mcap.empty()) throw cstr::ParameterError("export: give --csv FILE or --mcap FILE");
    const auto files = filesOf(c.db, c.all_segments);
    const auto window = h::resolveWindow(c.from, c.to, files);
    return mcap.empty() ? runCsv(s, files, window) : runMcap(s, files, window);
  }

  int runMcap(const Shared& s, const std::vector<std::string>& files, const h::TimeWindow& window) const {
    if (with_hash) throw cstr::ParameterError("with-hash: CSV only; an MCAP message carries its rid");
    // A file that fails verification is not handed on as if it were the record.
    if (!unverified) {
      const auto v = h::verifyFiles(files, 1);
      if (const auto* p = v.firstProblem()) {
        std::cerr << "cstr-historian: error: " << c.db << " fails verification (" << p->kind << " at rid " << p->rid
                  << (p->table.empty() ? "" : " in " + p->table) << ": " << p->detail
                  << "); nothing exported (--unverified exports it anyway)\n";
        return code(ExitCode::Failure);
      }
    }
    h::McapExportOptions mo;
    mo.files = files;
    mo.window = window;
    mo.loops = loopSet(c.loops);
    for (const auto& t : topics) {
      const auto tab = parseTopic(t);
      if (h::spec(tab).topic.empty())
        throw cstr::ParameterError("topic '" + t + "' is not a DDS topic; MCAP exports the cstr/* topics");
      mo.tables.push_back(tab);
    }
    h::McapExportResult r;
    writeFile("mcap", mcap, std::ios::binary, [&](std::ostream& out) { r = h::exportMcap(mo, out); });
    printOutcome(s.as_json,
                 {{"file", mcap},
                  {"messages", r.messages},
                  {"chunks", r.chunks},
                  {"per_topic", r.per_topic},
                  {"first_src_ns", r.messages ? nlohmann::json(r.first_src_ns) : nlohmann::json()},
                  {"last_src_ns", r.messages ? nlohmann::json(r.last_src_ns) : nlohmann::json()},
                  {"verified", !unverified}},
                 "wrote " + mcap + ": " +
                     countAndSpan(r.messages,
                                  r.messages == 0 ? std::string("messages")
                                                  : "messages on " + std::to_string(r.per_topic.size()) + " topic(s)",
                                  "source time", r.first_src_ns, r.last_src_ns) +
                     (unverified ? " (the chain was not verified: --unverified)" : " (chain verified first)"));
    return code(ExitCode::Ok);
  }

  int runCsv(const Shared& s, const std::vector<std::string>& files, const h::TimeWindow& window) const {
    if (topics.size() != 1)
      throw cstr::ParameterError("topic: CSV export takes exactly one topic or table, got " +
                                 std::to_string(topics.size()));
    h::ExportOptions eo;
    eo.files = files;
    eo.table = parseTopic(topics.front());
    eo.window = window;
    eo.loops = loopSet(c.loops);
    eo.with_hash = with_hash;
    // Standard output holds the CSV: the sentence goes to stderr, and a JSON document has no room.
    if (csv == "-" && s.as_json) throw cstr::ParameterError("json: --csv - writes the CSV to standard output");
    h::CsvExportResult r;
    if (csv == "-") r = h::exportCsv(eo, std::cout);
    else writeFile("csv", csv, std::ios::out, [&](std::ostream& out) { r = h::exportCsv(eo, out); });
    const std::string table(h::spec(eo.table).name);
    const std::string where = csv == "-" ? "standard output" : csv;
    printOutcome(s.as_json,
                 {{"file", csv},
                  {"table", table},
                  {"rows", r.rows},
                  {"first_ns", r.rows ? nlohmann::json(r.first_ns) : nlohmann::json()},
                  {"last_ns", r.rows ? nlohmann::json(r.last_ns) : nlohmann::json()}},
                 "wrote " + where + ": " +
                     countAndSpan(r.rows, "rows of " + table, h::spec(eo.table).dds_sample ? "source time" : "time",
                                  r.first_ns, r.last_ns),
                 csv == "-");
    return code(ExitCode::Ok);
  }
};

struct AuditCommand {
  CLI::App* sub = nullptr;
  Common c;
  h::AuditOptions cfg;
  bool no_png = false;

  void declare(CLI::App& app, Shared& s) {
    sub = app.add_subcommand(
        "audit", "Report (Markdown, JSON, PNG) from the database alone; exit 0 PASS, 5 PASS WITH FINDINGS, 1 FAIL");
    cstr::tooling::addCommonOptions(*sub, s.log_level);
    addReadOptions(sub, c);
    // --out-dir as in cstr-sim; --out, its first name, still works.
    sub->add_option("--out-dir,--out", cfg.out_dir, "Output directory")->capture_default_str();
    sub->add_option("--name", cfg.name, "Report file name stem")->capture_default_str();
    sub->add_option("--tolerance", cfg.reexec.abs_tol, "Re-execution: absolute tolerance on u [1/min]")
        ->capture_default_str();
    sub->add_option("--rel-tolerance", cfg.reexec.rel_tol, "Re-execution: relative tolerance on u")
        ->capture_default_str();
    sub->add_option("--warmup", cfg.reexec.warmup, "Re-execution: samples not compared after a warm start")
        ->capture_default_str();
    sub->add_option("--grace-samples", cfg.findings.grace_samples,
                    "Findings: samples the plant may take to apply the named controller or a new setpoint")
        ->check(CLI::Range(uint64_t{1}, uint64_t{1'000'000}))
        ->capture_default_str();
    sub->add_flag("--no-png", no_png, "Do not draw the trend plots");
    sub->add_flag("--json", s.as_json, kJsonHelp);
  }

  int run(const Shared& s) {
    cfg.files = filesOf(c.db, c.all_segments);
    cfg.window = h::resolveWindow(c.from, c.to, cfg.files);
    cfg.loops = loopSet(c.loops);
    cfg.png = !no_png;
    cfg.command_line = h::shellCommand(s.argv);
    const auto out = h::writeAudit(cfg);
    const std::string verdict(h::toString(out.verdict));
    std::string files = out.markdown_path + ", " + out.json_path;
    for (const auto& p : out.png_paths) files += ", " + p;
    printOutcome(s.as_json,
                 {{"verdict", verdict},
                  {"chain_ok", out.chain_ok},
                  {"lost", out.lost},
                  {"unexplained", out.unexplained},
                  {"findings", out.findings.size()},
                  {"alarms", out.alarms},
                  {"markdown", out.markdown_path},
                  {"json", out.json_path},
                  {"png", out.png_paths}},
                 "audit " + verdict + ": chain " + (out.chain_ok ? "intact" : "FAILED") + ", " +
                     std::to_string(out.lost) + " samples lost, " + std::to_string(out.unexplained) +
                     " commands unexplained, " + std::to_string(out.findings.size()) + " findings, " +
                     std::to_string(out.alarms) + " alarms; wrote " + files);
    return code(h::exitCode(out.verdict));
  }
};

struct SchemaCommand {
  CLI::App* sub = nullptr;
  bool markdown = false;

  void declare(CLI::App& app, Shared& s) {
    sub = app.add_subcommand("schema", "Print the SQL schema this version writes");
    cstr::tooling::addCommonOptions(*sub, s.log_level);
    sub->add_flag("--markdown", markdown, "Print the tables and their columns as Markdown (docs/historian.md)");
    sub->add_flag("--json", s.as_json, "Print the tables and their columns as one JSON document");
  }

  int run(const Shared& s) const {
    if (s.as_json && markdown) throw cstr::ParameterError("schema: --json or --markdown, not both");
    if (s.as_json) {
      std::cout << schemaDoc().dump(2) << std::endl;
      return code(ExitCode::Ok);
    }
    if (markdown) printSchemaMarkdown();
    else
      std::cout << "-- cstr-historian schema version " << h::kSchemaVersion << " (PRAGMA user_version), "
                << "PRAGMA application_id = " << h::kApplicationId << " ('CSTR')\n"
                << h::createSql();
    std::cerr << "schema version " << h::kSchemaVersion << ": " << h::allTables().size() << " tables" << std::endl;
    return code(ExitCode::Ok);
  }
};

struct BenchCommand {
  CLI::App* sub = nullptr;
  h::BenchOptions cfg;
  std::string mode = "batched";
  std::string sync = "normal";

  void declare(CLI::App& app, Shared& s) {
    sub = app.add_subcommand("bench", "Ingest benchmark on synthetic rows (see scripts/bench_historian.sh)");
    cstr::tooling::addCommonOptions(*sub, s.log_level);
    sub->add_option("--out", cfg.path, "Database (or CSV) to create")->required();
    sub->add_option("--mode", mode,
                    "batched (the recorder's Store) | per-insert (plain table, one INSERT per "
                    "transaction) | csv (rows for sqlite3 .import)")
        ->check(CLI::IsMember({"batched", "per-insert", "csv"}))
        ->capture_default_str();
    sub->add_option("--rows", cfg.rows, "Rows")->capture_default_str();
    sub->add_option("--loops", cfg.loops, "Distinct loop ids")->capture_default_str();
    sub->add_option("--synchronous", sync, "normal | full")
        ->check(CLI::IsMember({"normal", "full"}))
        ->capture_default_str();
    sub->add_option("--batch-rows", cfg.batch_rows, "Batched: rows per commit at most")->capture_default_str();
    sub->add_option("--commit-ms", cfg.commit_ms, "Batched: commit latency bound [ms]")->capture_default_str();
    sub->add_flag("--commands", cfg.commands, "Batched: also a command answering each sample (cstr/command)");
    sub->add_flag("--json", s.as_json, kJsonHelp);
  }

  int run(const Shared& s) {
    cfg.mode = mode == "csv"          ? h::BenchMode::Csv
               : mode == "per-insert" ? h::BenchMode::PerInsert
                                      : h::BenchMode::Batched;
    cfg.synchronous = sync == "full" ? h::Synchronous::Full : h::Synchronous::Normal;
    const auto r = h::benchIngest(cfg);
    printOutcome(s.as_json,
                 {{"mode", mode},
                  {"rows", r.rows},
                  {"seconds", r.seconds},
                  {"cpu_seconds", r.cpu_seconds},
                  {"rows_per_s", r.rowsPerSecond()},
                  {"synchronous", sync}},
                 "wrote " + cfg.path + ": " + std::to_string(r.rows) + " rows " + mode + " (synchronous " + sync +
                     ") in " + fixed(r.seconds, 3) + " s, " + fixed(r.rowsPerSecond(), 0) + " rows/s, " +
                     fixed(r.cpu_seconds, 3) + " CPU-s");
    return code(ExitCode::Ok);
  }
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "cstr-historian: records every CSTR topic into SQLite with a SHA-256 hash chain; verifies, replays, "
      "exports and audits the record",
      "cstr-historian"};
  Shared shared;
  shared.argv.assign(argv, argv + argc);
  cstr::tooling::addCommonOptions(app, shared.log_level);
  app.require_subcommand(1);
  RecordCommand record;
  VerifyCommand verify;
  ReplayCommand replay;
  ExportCommand export_;
  AuditCommand audit;
  SchemaCommand schema;
  BenchCommand bench;
  record.declare(app, shared);
  verify.declare(app, shared);
  replay.declare(app, shared);
  export_.declare(app, shared);
  audit.declare(app, shared);
  schema.declare(app, shared);
  bench.declare(app, shared);

  // Every subcommand answers --version with the program's version.
  for (auto* sub : app.get_subcommands([](CLI::App*) { return true; }))
    sub->set_version_flag("--version", std::string("cstr-historian ") + cstr::kVersion);

  // `cstr-historian --db x verify` and `cstr-historian verify --db x` mean the same, as in cstrctl.
  std::vector<std::string> args = cstr::tooling::subcommandOptionsAnywhere(app, argc, argv);
  std::vector<char*> arg_ptrs;
  for (auto& a : args) arg_ptrs.push_back(a.data());
  return cstr::tooling::runMain(app, static_cast<int>(arg_ptrs.size()), arg_ptrs.data(), [&]() -> int {
    cstr::tooling::setupLogging("cstr-historian", record.sub->parsed()   ? record.so.log_level
                                                  : replay.sub->parsed() ? replay.so.log_level
                                                                         : shared.log_level);
    try {
      if (record.sub->parsed()) return record.run(shared);
      if (verify.sub->parsed()) return verify.run(shared);
      if (replay.sub->parsed()) return replay.run(shared);
      if (export_.sub->parsed()) return export_.run(shared);
      if (audit.sub->parsed()) return audit.run(shared);
      if (schema.sub->parsed()) return schema.run(shared);
      if (bench.sub->parsed()) return bench.run(shared);
    } catch (const h::DatabaseError& e) {
      std::cerr << "cstr-historian: error: " << e.what() << "\n";
      return code(ExitCode::Failure);
    } catch (const h::ReplayTimeout& e) {
      std::cerr << "cstr-historian: error: " << e.what() << "\n";
      return code(ExitCode::Timeout);
    }
    return code(ExitCode::BadArguments);
  });
}
