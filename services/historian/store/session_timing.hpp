#pragma once
// A controller status's declared session timing as the record keeps it: an object under
// kTimingKey beside the parameters (schema.hpp). The recorder writes it and the replayer and the
// audit read it with these two, so its spelling lives here once.
#include <nlohmann/json.hpp>
#include <optional>

#include "store/schema.hpp"

namespace cstr::historian {

struct SessionTiming {
  double period = 0.0;            // [model min]
  double deadline_periods = 0.0;  // [periods]
};

/// The object recorded under kTimingKey.
inline nlohmann::ordered_json timingJson(const SessionTiming& t) {
  return {{"period", t.period}, {"deadline_periods", t.deadline_periods}};
}

/// The timing recorded in a status's parameters object; nullopt where none is (a record from
/// before controllers declared it) or it is not two numbers.
inline std::optional<SessionTiming> recordedTiming(const nlohmann::ordered_json& parameters) {
  if (!parameters.is_object()) return std::nullopt;
  const auto t = parameters.find(kTimingKey);
  if (t == parameters.end() || !t->is_object()) return std::nullopt;
  const auto p = t->find("period"), d = t->find("deadline_periods");
  if (p == t->end() || d == t->end() || !p->is_number() || !d->is_number()) return std::nullopt;
  return SessionTiming{p->get<double>(), d->get<double>()};
}

}  // namespace cstr::historian
