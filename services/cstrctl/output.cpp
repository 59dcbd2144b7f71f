#include "output.hpp"

#include <algorithm>
#include <cstdio>
#include <ctime>
#include <sstream>
#include <vector>

namespace cstr::cli {

namespace {

using json = nlohmann::json;

std::string num(const json& v, int digits = 5) {
  if (!v.is_number()) return "-";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v.get<double>());
  return buf;
}

/// Columns padded to their widest cell: a small table without a library.
std::string table(const std::vector<std::vector<std::string>>& rows) {
  std::vector<std::size_t> width;
  for (const auto& r : rows)
    for (std::size_t i = 0; i < r.size(); ++i) {
      if (width.size() <= i) width.push_back(0);
      width[i] = std::max(width[i], r[i].size());
    }
  std::ostringstream os;
  for (const auto& r : rows) {
    std::string line;
    for (std::size_t i = 0; i < r.size(); ++i) {
      line += r[i];
      if (i + 1 < r.size()) line += std::string(width[i] - r[i].size() + 2, ' ');
    }
    os << line << '\n';
  }
  return os.str();
}

std::string controllersTable(const json& list) {
  if (!list.is_array() || list.empty()) return "controllers: none seen\n";
  std::vector<std::vector<std::string>> rows{
      {"ID", "ALGORITHM", "ROLE", "ALIVE", "STRENGTH", "EPOCH", "LAST U", "AIMS AT", "STATUS AGE", "PARAMETERS"}};
  for (const auto& c : list) {
    std::string params;
    if (at(c, "parameters").is_object())
      for (const auto& [k, v] : at(c, "parameters").items())
        params += (params.empty() ? "" : " ") + k + "=" + num(v, 4);
    rows.push_back({str(at(c, "id")), str(at(c, "algorithm")), str(at(c, "role")),
                    at(c, "alive") == true ? "yes" : "NO", str(at(c, "strength")), str(at(c, "epoch")),
                    num(at(c, "last_u")),
                    // An economic target (mpc's max_yield) in place of the setpoint, in mol/L.
                    at(c, "target_c_b").is_number() ? "C_B = " + num(at(c, "target_c_b"), 5) : "setpoint",
                    str(at(c, "last_status_ms")) + " ms", params});
  }
  return table(rows);
}

std::string clockTime(int64_t wall_ns) {
  const std::time_t secs = static_cast<std::time_t>(wall_ns / 1000000000);
  std::tm tm{};
  localtime_r(&secs, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%H:%M:%S", &tm);
  char out[48];
  std::snprintf(out, sizeof out, "%s.%03d", buf, static_cast<int>((wall_ns / 1000000) % 1000));
  return out;
}

std::string formatStatus(const json& b) {
  std::ostringstream os;
  os << "loop " << str(at(b, "loop")) << '\n';
  const json plant = at(b, "plant");
  if (plant.is_object()) {
    os << "plant:  " << str(at(plant, "mode")) << " at sample " << str(at(plant, "seq"))
       << " (t = " << num(at(plant, "model_time"), 6) << " min)\n"
       << "        C_B = " << num(at(plant, "c_b")) << " mol/L, setpoint " << num(at(plant, "setpoint"))
       << " mol/L, C_A = " << num(at(plant, "c_a")) << " mol/L, C_Af = " << num(at(plant, "c_af")) << " mol/L\n"
       << "        D = " << num(at(plant, "u_applied")) << " 1/min from '" << str(at(plant, "applied_controller"))
       << "'\n";
    const json peak = at(plant, "peak");
    if (peak.is_object()) {
      if (at(peak, "clamped").is_boolean() && at(peak, "clamped").get<bool>())
        os << "        setpoint in force " << num(at(peak, "setpoint_in_force")) << " mol/L (requested "
           << num(at(peak, "setpoint_requested")) << " mol/L is unreachable at this C_Af)\n";
      os << "        yield peak: C_B at most " << num(at(peak, "reachable_max"))
         << " mol/L with D <= " << num(at(peak, "d_limit")) << " 1/min (peak D* = " << num(at(peak, "d_peak"))
         << " 1/min), " << str(at(peak, "branch")) << " branch\n";
    }
  } else {
    os << "plant:  no measurement received\n";
  }
  const json active = at(b, "active");
  os << "active: "
     << (at(active, "id").is_string() && !at(active, "id").get<std::string>().empty() ? str(at(active, "id")) : "none")
     << " (epoch " << str(at(active, "epoch")) << ")";
  if (at(b, "setpoint").is_number()) os << ", supervisor setpoint " << num(at(b, "setpoint")) << " mol/L";
  os << '\n' << controllersTable(at(b, "controllers"));
  const json alarms = at(b, "alarms");
  const std::string waiting = at(b, "unacknowledged").is_number() && at(b, "unacknowledged").get<int64_t>() > 0
                                  ? " (" + str(at(b, "unacknowledged")) + " unacknowledged: cstrctl alarms)"
                                  : "";
  if (!alarms.is_array() || alarms.empty()) {
    os << "alarms: none active" << waiting << "\n";
  } else {
    os << "alarms:" << waiting << "\n";
    for (const auto& a : alarms)
      os << "  " << str(at(a, "severity")) << "  " << str(at(a, "code")) << ": " << str(at(a, "text")) << '\n';
  }
  return os.str();
}

std::string formatAlarms(const json& b) {
  const json list = at(b, "alarms");
  if (!list.is_array() || list.empty()) return "no standing alarms\n";
  std::vector<std::vector<std::string>> rows{{"id", "state", "severity", "code", "count", "since", "text"}};
  for (const auto& a : list)
    rows.push_back({str(at(a, "id")), str(at(a, "state")), str(at(a, "severity")), str(at(a, "code")),
                    str(at(a, "count")),
                    clockTime(at(a, "since_wall_ns").is_number_integer() ? at(a, "since_wall_ns").get<int64_t>() : 0),
                    str(at(a, "text"))});
  return table(rows);
}

std::string formatEvents(const json& b) {
  const json list = at(b, "events");
  if (!list.is_array() || list.empty()) return "no events\n";
  std::vector<std::vector<std::string>> rows;
  for (const auto& e : list)
    rows.push_back({clockTime(at(e, "wall_time_ns").is_number_integer() ? at(e, "wall_time_ns").get<int64_t>() : 0),
                    str(at(e, "severity")), str(at(e, "source")), str(at(e, "code")), str(at(e, "text"))});
  return table(rows);
}

}  // namespace

const json& at(const json& j, const char* k) {
  static const json null_value;
  if (!j.is_object()) return null_value;
  auto it = j.find(k);
  return it == j.end() ? null_value : *it;
}

std::string str(const json& v) {
  if (v.is_string()) return v.get<std::string>();
  if (v.is_null()) return "-";
  return v.dump();
}

std::string formatReply(const std::string& command, const std::string& message, const nlohmann::json& body) {
  if (command == "status" && body.is_object()) return formatStatus(body);
  if (command == "controllers" && body.is_object()) return controllersTable(at(body, "controllers"));
  if (command == "events" && body.is_object()) return formatEvents(body);
  if (command == "alarms" && body.is_object()) return formatAlarms(body);
  return message + '\n';
}

}  // namespace cstr::cli
