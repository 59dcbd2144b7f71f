#include "history.hpp"

#include <cctype>
#include <limits>
#include <utility>

#include "cstr/loop_enums.hpp"
#include "cstr/validation.hpp"
#include "store/database.hpp"
#include "audit/exporter.hpp"
#include "store/schema.hpp"
#include "store/time_window.hpp"

namespace cstr::hmi {

namespace hist = cstr::historian;

EvenDecimator::EvenDecimator(std::size_t max) : max_(max == 0 ? 1 : max) {}

void EvenDecimator::add(const TrendPoint& p) {
  if (seen_++ % stride_ == 0) {
    kept_.push_back(p);
    if (kept_.size() >= 2 * max_) {
      // Keep samples 0, 2s, 4s, ...: still evenly spaced, at twice the stride.
      std::deque<TrendPoint> half;
      for (std::size_t i = 0; i < kept_.size(); i += 2) half.push_back(kept_[i]);
      kept_ = std::move(half);
      stride_ *= 2;
    }
  }
  newest_ = p;
}

std::deque<TrendPoint> EvenDecimator::points() const {
  auto out = kept_;
  if (newest_ && (out.empty() || out.back().seq != newest_->seq || out.back().wall_ns != newest_->wall_ns))
    out.push_back(*newest_);
  return out;
}

namespace {
// NaN is stored as NULL (database.hpp); the live trend sends it as null, so must the review.
double realOrNaN(const hist::Statement& st, int c) {
  return st.isNull(c) ? std::numeric_limits<double>::quiet_NaN() : st.real(c);
}

// The record's spelling as the trend's mode (TrendPoint::mode: the wire order, which PlantMode's is).
int modeOf(std::string_view text) { return static_cast<int>(parseEnum<PlantMode>(text).value_or(PlantMode::Normal)); }
}  // namespace

std::variant<HistoryQuery, Answer> parseHistoryQuery(const std::string& query) {
  HistoryQuery q;
  for (const auto& [key, raw] : queryPairs(query)) {
    if (key == "from") {
      q.from = percentDecoded(raw, true);
    } else if (key == "to") {
      q.to = percentDecoded(raw, true);
    } else {
      return errorAnswer(400, "query parameter '" + printable(key) + "' is unknown; allowed: from, to");
    }
  }
  return q;
}

History::History(std::string path) : path_(std::move(path)) {
  try {
    (void)hist::Database::openExisting(path_, false, true);
  } catch (const hist::DatabaseError& e) {
    throw ParameterError("--historian-db = '" + path_ + "' is not a readable historian database: " + e.what());
  }
}

std::variant<nlohmann::json, Answer> History::read(const std::string& loop, const HistoryQuery& q,
                                                   std::size_t max) const {
  const std::vector<std::string> files{path_};
  const auto span = hist::recordedSpan(files);
  const int64_t first = span.first_ns, last = span.last_ns;
  hist::ExportOptions o;
  o.files = files;
  o.table = hist::Table::Measurement;
  o.loops = {loop};
  o.check_integrity = false;  // checked once at start; a review must not read every page per request
  const auto instant = [&](const char* field, const std::string& text, int64_t open) -> std::variant<int64_t, Answer> {
    if (text.empty()) return open;
    try {
      return hist::parseInstant(text, span);
    } catch (const ParameterError& e) {
      return errorAnswer(400, std::string(field) + ": " + printable(e.what(), 400));
    }
  };
  const auto from = instant("from", q.from, first);
  if (const auto* a = std::get_if<Answer>(&from)) return *a;
  const auto to = instant("to", q.to, last);
  if (const auto* a = std::get_if<Answer>(&to)) return *a;
  o.window.from_ns = std::get<int64_t>(from);
  o.window.to_ns = std::get<int64_t>(to);
  if (o.window.from_ns > o.window.to_ns)
    return errorAnswer(
        400, "from = " + hist::isoUtc(o.window.from_ns) + " is after to = " + hist::isoUtc(o.window.to_ns) +
                 "; allowed: from <= to, within the recording " + hist::isoUtc(first) + " .. " + hist::isoUtc(last));

  const auto m = hist::Table::Measurement;
  const auto col = [m](std::string_view name) { return hist::columnIndex(m, name) + 1; };  // rid first
  const int seq = col("seq"), wall = col("wall_ns"), mt = col("model_time"), ca = col("c_a"), cb = col("c_b"),
            caf = col("c_af"), sp = col("setpoint"), u = col("u_applied"), applied = col("applied_controller"),
            mode = col("mode");
  EvenDecimator keep(max);
  hist::readRows(o, [&](const hist::Statement& st) {
    TrendPoint p;
    p.seq = static_cast<uint64_t>(st.i64(seq));
    p.wall_ns = st.i64(wall);
    p.model_time = realOrNaN(st, mt);
    p.c_a = realOrNaN(st, ca);
    p.c_b = realOrNaN(st, cb);
    p.c_af = realOrNaN(st, caf);
    p.setpoint = realOrNaN(st, sp);
    p.u = realOrNaN(st, u);
    p.applied = std::string(st.text(applied));
    p.mode = modeOf(st.text(mode));
    keep.add(p);
  });
  const auto points = keep.points();
  nlohmann::json body = Trend::thinned(points, max);
  body["loop"] = loop;
  body["from"] = hist::isoUtc(o.window.from_ns);
  body["to"] = hist::isoUtc(o.window.to_ns);
  body["samples"] = keep.seen();
  body["points"] = body["t"].size();
  body["decimated"] = body["t"].size() < keep.seen();
  body["max_points"] = max;
  return body;
}

}  // namespace cstr::hmi
