// Whole database files as `cstr-historian replay`, `export`, `verify` and `audit` open them: the
// file checks (ours, not corrupt), the chain verification, the time range and every row of every
// topic decoded in replay order. Input: the bytes of a file (seeds: small real databases from
// `cstr-historian bench`). Properties: a foreign or damaged file is refused with DatabaseError
// (or ParameterError), never a crash, a hang or a sanitizer report.
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include "cstr/validation.hpp"
#include "store/database.hpp"
#include "store/schema.hpp"
#include "store/time_window.hpp"
#include "dds/topic_codec.hpp"
#include "store/verify.hpp"

namespace h = cstr::historian;

namespace {
template <class T>
void decodeRows(const h::Database& db, h::Table t) {
  h::Statement s = db.prepare(h::selectSql(t) + " ORDER BY src_ns, rid");
  T sample;
  for (int n = 0; n < 100000 && s.step(); ++n) h::decode(s, sample);
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path =
      (std::filesystem::temp_directory_path() / ("cstr-fuzz-db-" + std::to_string(getpid()) + ".db")).string();
  {
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  try {
    h::Database db = h::Database::openExisting(path, false, true);
    (void)h::verifySegment(db, 10);
    (void)h::recordedSpan({path});
    using namespace cstr::msg;
    decodeRows<Measurement>(db, h::Table::Measurement);
    decodeRows<Command>(db, h::Table::Command);
    decodeRows<Setpoint>(db, h::Table::Setpoint);
    decodeRows<ActiveController>(db, h::Table::ActiveController);
    decodeRows<ControllerStatus>(db, h::Table::ControllerStatus);
    decodeRows<Tuning>(db, h::Table::Tuning);
    decodeRows<Disturbance>(db, h::Table::Disturbance);
    decodeRows<Event>(db, h::Table::Event);
    decodeRows<Request>(db, h::Table::Request);
    decodeRows<Reply>(db, h::Table::Reply);
  } catch (const h::DatabaseError&) {
  } catch (const cstr::ParameterError&) {
  }
  std::filesystem::remove(path);
  std::filesystem::remove(path + "-wal");
  std::filesystem::remove(path + "-shm");
  return 0;
}
