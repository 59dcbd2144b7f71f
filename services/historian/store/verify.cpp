#include "store/verify.hpp"

#include <functional>

#include <nlohmann/json.hpp>

#include <memory>
#include <sstream>

#include "store/hash_chain.hpp"
#include "store/schema.hpp"

namespace cstr::historian {

namespace {

struct Cursor {
  const TableSpec* spec;
  std::unique_ptr<Statement> stmt;
  bool valid = false;
  void next() { valid = stmt->step(); }
  [[nodiscard]] int64_t rid() const { return stmt->i64(0); }
};

// The canonical form from the values SQLite returns, typed by what is actually stored (a value
// whose storage class was changed no longer matches the recorder's encoding).
void canonicalOf(const Cursor& c, CanonicalRow& canon) {
  canon.begin(c.spec->name, c.rid());
  const int n = static_cast<int>(c.spec->columns.size());
  for (int i = 1; i <= n; ++i) {
    switch (c.stmt->columnType(i)) {
      case SQLITE_INTEGER: canon.integer(c.stmt->i64(i)); break;
      case SQLITE_FLOAT: canon.real(c.stmt->real(i)); break;
      case SQLITE_TEXT: canon.text(c.stmt->text(i)); break;
      case SQLITE_BLOB: canon.blob(c.stmt->blob(i)); break;
      default: canon.null(); break;
    }
  }
}

Digest storedHash(const Cursor& c) {
  Digest d{};
  const auto b = c.stmt->blob(static_cast<int>(c.spec->columns.size()) + 1);
  if (b.size() == d.size()) std::copy(b.begin(), b.end(), d.begin());
  return d;
}

std::string shortHex(const Digest& d) { return toHex(d).substr(0, 16); }

/// A row of one rid: its table, its stored hash and the hash its content chains to.
struct Member {
  const TableSpec* spec;
  Digest stored;
  Digest computed;
};

/// Judges the rows that hold one rid inside the chain: the one that chains (or, after a deletion,
/// the first) is genuine and the others inserted; with none, the first was altered. Returns the
/// hash the next row chains from.
Digest judgeRid(const std::vector<Member>& group, int64_t rid, bool after_deletion,
                const std::function<void(ChainProblem)>& add) {
  const std::string rid_s = std::to_string(rid);
  const Member* genuine = nullptr;
  for (const auto& m : group)
    if (m.computed == m.stored) {
      genuine = &m;
      break;
    }
  if (after_deletion && genuine == nullptr) genuine = &group.front();
  if (genuine != nullptr) {
    for (const auto& m : group)
      if (&m != genuine)
        add({"inserted", rid, rid, std::string(m.spec->name),
             "row rid " + rid_s + " in table " + std::string(m.spec->name) + " duplicates the record id of a row in " +
                 std::string(genuine->spec->name) + " and does not belong to the chain (inserted)"});
    return genuine->stored;
  }
  const Member& first = group.front();
  add({"altered", rid, rid, std::string(first.spec->name),
       "row rid " + rid_s + " in table " + std::string(first.spec->name) + " was altered: stored hash " +
           shortHex(first.stored) + "..., its content hashes to " + shortHex(first.computed) + "..."});
  for (std::size_t i = 1; i < group.size(); ++i)
    add({"inserted", rid, rid, std::string(group[i].spec->name),
         "row rid " + rid_s + " in table " + std::string(group[i].spec->name) + " duplicates a record id (inserted)"});
  return first.stored;  // re-anchor: later rows are judged on their own
}

}  // namespace

SegmentVerification verifySegment(const Database& db, std::size_t max_problems) {
  SegmentVerification v;
  v.path = db.path();
  v.first_rid = std::stoll(db.meta("chain_first_rid").value_or("1"));
  v.prev_hex = db.meta("chain_prev_hash").value_or("");
  const auto start = digestFromHex(v.prev_hex);
  auto add = [&](ChainProblem p) {
    if (v.problems.size() < max_problems) v.problems.push_back(std::move(p));
    else v.truncated = true;
  };
  if (!start) {
    add({"head", 0, 0, "meta", "meta.chain_prev_hash is missing or not a SHA-256 value"});
    return v;
  }
  Digest head_hash{};
  {
    Statement h = db.prepare("SELECT last_rid, last_hash FROM chain_head WHERE id = 1");
    if (!h.step()) {
      add({"head", 0, 0, "chain_head", "chain_head row is missing"});
      return v;
    }
    v.last_rid = h.i64(0);
    const auto b = h.blob(1);
    if (b.size() == 32) std::copy(b.begin(), b.end(), head_hash.begin());
    v.head_hex = toHex(head_hash);
  }

  std::vector<Cursor> cursors;
  for (const auto& t : allTables()) {
    Cursor c{&t, std::make_unique<Statement>(db.prepare(selectSql(t.id) + " ORDER BY rid"))};
    c.next();
    cursors.push_back(std::move(c));
  }

  HashChain chain(*start);
  CanonicalRow canon;
  Digest prev = *start;
  int64_t expected = v.first_rid;
  std::vector<Member> group;
  while (true) {
    int64_t rid = INT64_MAX;
    for (const auto& c : cursors)
      if (c.valid) rid = std::min(rid, c.rid());
    if (rid == INT64_MAX) break;
    // Every row holding this rid (more than one means rows were inserted).
    group.clear();
    for (auto& c : cursors) {
      while (c.valid && c.rid() == rid) {
        canonicalOf(c, canon);
        group.push_back({c.spec, storedHash(c), chain.link(prev, canon.bytes())});
        ++v.rows;
        c.next();
      }
    }
    const std::string rid_s = std::to_string(rid);
    if (rid > v.last_rid) {
      for (const auto& m : group)
        add({"inserted", rid, rid, std::string(m.spec->name),
             "row rid " + rid_s + " in table " + std::string(m.spec->name) +
                 " lies beyond the recorded chain head (rid " + std::to_string(v.last_rid) + ")"});
      prev = group.front().stored;
      expected = rid + 1;
      continue;
    }
    bool after_deletion = false;
    if (rid < expected) {
      for (const auto& m : group)
        add({"inserted", rid, rid, std::string(m.spec->name),
             "row rid " + rid_s + " in table " + std::string(m.spec->name) +
                 " precedes this segment's chain start (rid " + std::to_string(v.first_rid) + ")"});
      continue;
    }
    if (rid > expected) {
      add({"deleted", expected, rid - 1, "",
           rid - 1 == expected
               ? "row rid " + std::to_string(expected) + " is missing (deleted)"
               : "rows rid " + std::to_string(expected) + ".." + std::to_string(rid - 1) + " are missing (deleted)"});
      after_deletion = true;  // the next row cannot chain from what is gone: re-anchor on it
    }
    prev = judgeRid(group, rid, after_deletion, add);
    expected = rid + 1;
  }
  if (expected <= v.last_rid)
    add({"deleted", expected, v.last_rid, "",
         "rows rid " + std::to_string(expected) + ".." + std::to_string(v.last_rid) +
             " up to the recorded chain head are missing (deleted)"});
  else if (v.problems.empty() && prev != head_hash)
    add({"head", v.last_rid, v.last_rid, "chain_head",
         "the last row's hash " + shortHex(prev) + "... differs from the recorded head " + shortHex(head_hash) +
             "..."});
  return v;
}

VerifyResult verifyFiles(const std::vector<std::string>& paths, std::size_t max_problems) {
  VerifyResult r;
  for (const auto& p : paths) {
    Database db = Database::openExisting(p, false, true);
    // One read transaction: the head and every row from the same snapshot, even while a
    // recorder keeps committing to the file.
    db.exec("BEGIN");
    r.segments.push_back(verifySegment(db, max_problems));
    db.exec("COMMIT");
  }
  for (std::size_t i = 1; i < r.segments.size(); ++i) {
    const auto& a = r.segments[i - 1];
    const auto& b = r.segments[i];
    if (b.first_rid != a.last_rid + 1 || b.prev_hex != a.head_hex)
      r.links.push_back({"link", b.first_rid, b.first_rid, "",
                         b.path + " does not continue the chain of " + a.path + " (expected start rid " +
                             std::to_string(a.last_rid + 1) + " after head " + a.head_hex.substr(0, 16) +
                             "..., found rid " + std::to_string(b.first_rid) + " after " + b.prev_hex.substr(0, 16) +
                             "...)"});
  }
  return r;
}

std::optional<std::string> storedHashAt(const std::vector<std::string>& paths, int64_t rid) {
  for (const auto& p : paths) {
    Database db = Database::openExisting(p, false);
    for (const auto& t : allTables()) {
      Statement s = db.prepare("SELECT hash FROM " + std::string(t.name) + " WHERE rid = ?1");
      s.bind(1, rid);
      if (s.step()) return toHex(s.blob(0));
    }
  }
  return std::nullopt;
}

bool VerifyResult::ok() const {
  if (!links.empty()) return false;
  for (const auto& s : segments)
    if (!s.ok()) return false;
  return true;
}

const ChainProblem* VerifyResult::firstProblem() const {
  for (std::size_t i = 0; i < segments.size(); ++i) {
    for (const auto& l : links)
      if (i > 0 && l.rid == segments[i].first_rid) return &l;
    if (!segments[i].problems.empty()) return &segments[i].problems.front();
  }
  return links.empty() ? nullptr : &links.front();
}

nlohmann::json VerifyResult::toJson() const {
  auto problem = [](const ChainProblem& p) {
    return nlohmann::json{
        {"kind", p.kind}, {"rid", p.rid}, {"last_rid", p.last_rid}, {"table", p.table}, {"detail", p.detail}};
  };
  nlohmann::json j;
  j["ok"] = ok();
  j["segments"] = nlohmann::json::array();
  uint64_t rows = 0;
  for (const auto& s : segments) {
    nlohmann::json js{{"path", s.path},         {"rows", s.rows},          {"first_rid", s.first_rid},
                      {"last_rid", s.last_rid}, {"prev_hash", s.prev_hex}, {"head_hash", s.head_hex},
                      {"ok", s.ok()},           {"truncated", s.truncated}};
    js["problems"] = nlohmann::json::array();
    for (const auto& p : s.problems) js["problems"].push_back(problem(p));
    j["segments"].push_back(js);
    rows += s.rows;
  }
  j["rows"] = rows;
  j["links"] = nlohmann::json::array();
  for (const auto& l : links) j["links"].push_back(problem(l));
  if (const auto* f = firstProblem()) j["first_problem"] = problem(*f);
  if (!segments.empty()) j["head_hash"] = segments.back().head_hex;
  return j;
}

std::string VerifyResult::summary() const {
  std::ostringstream os;
  uint64_t rows = 0;
  for (const auto& s : segments) rows += s.rows;
  if (ok()) {
    os << "OK: " << rows << " rows in " << segments.size() << " file(s), chain intact";
    if (!segments.empty())
      os << "; first rid " << segments.front().first_rid << ", head rid " << segments.back().last_rid << " sha256 "
         << segments.back().head_hex;
    os << "\n";
    return os.str();
  }
  std::size_t n = links.size();
  for (const auto& s : segments) n += s.problems.size();
  os << "FAILED: " << n << " problem(s) in " << rows << " rows\n";
  if (const auto* f = firstProblem()) os << "first: " << f->kind << ": " << f->detail << "\n";
  for (const auto& s : segments) {
    for (const auto& p : s.problems) os << "  " << s.path << ": " << p.kind << ": " << p.detail << "\n";
    if (s.truncated) os << "  " << s.path << ": (more problems not listed)\n";
  }
  for (const auto& l : links) os << "  link: " << l.detail << "\n";
  return os.str();
}

}  // namespace cstr::historian
