#include "store/time_window.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <ctime>

#include "cstr/validation.hpp"
#include "store/database.hpp"
#include "store/schema.hpp"

namespace cstr::historian {

namespace {
[[noreturn]] void bad(std::string_view text) {
  throw ParameterError("time '" + std::string(text) +
                       "' is not understood; allowed: YYYY-MM-DDTHH:MM:SS[.fff][Z] (UTC, years 1970..2261), +SECONDS "
                       "(after the first recorded measurement), -SECONDS (before the last), SECONDS <= 1e10");
}
}  // namespace

int64_t parseInstant(std::string_view text, const RecordedSpan& span) {
  if (text.empty()) bad(text);
  if (text[0] == '+' || text[0] == '-') {
    if (span.empty())
      throw ParameterError("time '" + std::string(text) +
                           "': an offset counts from the first (+) or last (-) recorded measurement, and the record "
                           "holds none; give an instant YYYY-MM-DDTHH:MM:SS[.fff]Z instead");
    double s = 0.0;
    const auto* end = text.data() + text.size();
    const auto r = std::from_chars(text.data() + 1, end, s);
    // At most ~317 years: the offset and the instant both stay inside int64 nanoseconds.
    if (r.ec != std::errc() || r.ptr != end || !std::isfinite(s) || s < 0 || s > 1e10) bad(text);
    const auto off = static_cast<int64_t>(std::llround(s * 1e9));
    int64_t at = 0;
    if (text[0] == '+' ? __builtin_add_overflow(span.first_ns, off, &at)
                       : __builtin_sub_overflow(span.last_ns, off, &at))
      bad(text);
    return at;
  }
  std::tm tm{};
  int year = 0, month = 0, day = 0, hour = 0, minute = 0;
  double sec = 0.0;
  char tail[8] = {};
  const std::string s(text);
  const int n = std::sscanf(s.c_str(), "%4d-%2d-%2dT%2d:%2d:%lf%7s", &year, &month, &day, &hour, &minute, &sec, tail);
  // Nanoseconds since 1970 in an int64 reach to 2262; found by fuzz_historian_time_window.
  if (n < 6 || (n == 7 && std::string_view(tail) != "Z") || year < 1970 || year > 2261 || month < 1 || month > 12 ||
      day < 1 || day > 31 || hour < 0 || hour > 23 || minute < 0 || minute > 59 || !(sec >= 0) || sec >= 61)
    bad(text);
  tm.tm_year = year - 1900;
  tm.tm_mon = month - 1;
  tm.tm_mday = day;
  tm.tm_hour = hour;
  tm.tm_min = minute;
  tm.tm_sec = 0;
  const time_t t = timegm(&tm);
  return static_cast<int64_t>(t) * 1'000'000'000LL + static_cast<int64_t>(std::llround(sec * 1e9));
}

RecordedSpan recordedSpan(const std::vector<std::string>& files) {
  RecordedSpan span{std::numeric_limits<int64_t>::max(), std::numeric_limits<int64_t>::min(), 0};
  for (const auto& f : files) {
    Database db = Database::openExisting(f, false);
    Statement s =
        db.prepare("SELECT min(src_ns), max(src_ns), count(*) FROM " + std::string(spec(Table::Measurement).name));
    if (s.step() && !s.isNull(0)) {
      span.first_ns = std::min(span.first_ns, s.i64(0));
      span.last_ns = std::max(span.last_ns, s.i64(1));
      span.measurements += static_cast<uint64_t>(s.i64(2));
    }
  }
  if (span.empty()) return {};
  return span;
}

TimeWindow resolveWindow(const std::string& from, const std::string& to, const std::vector<std::string>& files) {
  TimeWindow w;
  if (from.empty() && to.empty()) return w;
  const auto span = recordedSpan(files);
  if (!from.empty()) w.from_ns = parseInstant(from, span);
  if (!to.empty()) w.to_ns = parseInstant(to, span);
  if (w.from_ns > w.to_ns) throw ParameterError("time window: --from is after --to");
  return w;
}

std::string isoUtc(int64_t ns) {
  const int64_t sec = ns >= 0 ? ns / 1'000'000'000 : (ns - 999'999'999) / 1'000'000'000;
  const auto ms = static_cast<int>((ns - sec * 1'000'000'000) / 1'000'000);
  const auto t = static_cast<time_t>(sec);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[64];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday,
                tm.tm_hour, tm.tm_min, tm.tm_sec, ms);
  return buf;
}

}  // namespace cstr::historian
