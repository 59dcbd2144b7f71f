// The MCAP writer of `cstr-historian export --mcap` (services/historian/audit/mcap_writer.cpp), pure: a
// minimal reader here walks the bytes as the spec lays them out (https://mcap.dev/spec) and
// checks every offset, index, count and CRC the writer put in. Node's @mcap/core reads real
// exports in test_historian.cpp (RecordedRun.ExportMcap...).
#include <gtest/gtest.h>

#include <map>
#include <sstream>
#include <stdexcept>

#include "audit/mcap_writer.hpp"

namespace h = cstr::historian;

namespace {

constexpr std::string_view kMagic{"\x89MCAP0\r\n", 8};

struct Record {
  uint8_t op = 0;
  uint64_t offset = 0;  // of the opcode, in the file
  std::string body;
};

// Little-endian reads over a byte string, throwing past its end (a truncated record is a failure).
struct Cursor {
  std::string_view b;
  std::size_t at = 0;
  std::string_view take(std::size_t n) {
    if (at + n > b.size()) throw std::out_of_range("read past the end at " + std::to_string(at));
    auto v = b.substr(at, n);
    at += n;
    return v;
  }
  template <class T>
  T le() {
    const auto s = take(sizeof(T));
    uint64_t v = 0;
    for (std::size_t i = 0; i < sizeof(T); ++i) v |= static_cast<uint64_t>(static_cast<unsigned char>(s[i])) << (8 * i);
    return static_cast<T>(v);
  }
  std::string str() { return std::string(take(le<uint32_t>())); }
  bool done() const { return at == b.size(); }
};

Record recordAt(std::string_view file, uint64_t offset) {
  Cursor c{file, offset};
  Record r;
  r.offset = offset;
  r.op = c.le<uint8_t>();
  r.body = std::string(c.take(c.le<uint64_t>()));
  return r;
}

struct Written {
  std::string bytes;
  h::McapStatistics stats;
};

// Two channels, `n` messages alternating between them, log_time 1000 + 10 i.
Written writeSample(int n, uint64_t chunk_bytes) {
  std::ostringstream out;
  h::McapWriterOptions o;
  o.chunk_bytes = chunk_bytes;
  o.compression = h::McapCompression::None;
  h::McapWriter w(out, o);
  const auto s = w.addSchema("cstr_historian.measurement", "jsonschema", R"({"type":"object"})");
  const auto a = w.addChannel(s, "cstr/measurement", "json", {{"table", "measurement"}});
  const auto b = w.addChannel(s, "cstr/command", "json");
  for (int i = 0; i < n; ++i)
    w.write(i % 2 ? b : a, static_cast<uint32_t>(i), 1000 + 10 * static_cast<uint64_t>(i),
            900 + 10 * static_cast<uint64_t>(i), R"({"i":)" + std::to_string(i) + "}");
  w.finish();
  return {out.str(), w.statistics()};
}

}  // namespace

TEST(HistorianCore, McapCrc32IsZlibs) {
  EXPECT_EQ(h::crc32("123456789"), 0xCBF43926u);
  EXPECT_EQ(h::crc32("6789", h::crc32("12345")), 0xCBF43926u);  // a running value continues
  EXPECT_EQ(h::crc32(""), 0u);
}

TEST(HistorianCore, McapFileHasEveryIndexAndOffsetRight) {
  const auto [file, stats] = writeSample(1000, 4096);
  ASSERT_GT(file.size(), 2 * kMagic.size());
  EXPECT_EQ(file.substr(0, 8), kMagic);
  EXPECT_EQ(file.substr(file.size() - 8), kMagic);
  EXPECT_EQ(recordAt(file, 8).op, 0x01);  // header first

  // Footer: the last record before the magic.
  const uint64_t footer_at = file.size() - 8 - (1 + 8 + 20);
  const Record footer = recordAt(file, footer_at);
  ASSERT_EQ(footer.op, 0x02);
  Cursor f{footer.body};
  const auto summary_start = f.le<uint64_t>();
  const auto summary_offset_start = f.le<uint64_t>();
  const auto summary_crc = f.le<uint32_t>();
  EXPECT_EQ(summary_crc,
            h::crc32(std::string_view(file).substr(summary_start, footer_at + 1 + 8 + 16 - summary_start)));
  EXPECT_EQ(recordAt(file, summary_start - 13).op, 0x0F) << "data end right before the summary";

  // Summary offsets: each names a group of records of its opcode, and together they tile the summary.
  std::map<uint8_t, std::vector<Record>> summary;
  uint64_t covered = 0;
  for (uint64_t at = summary_offset_start; at < footer_at;) {
    const Record so = recordAt(file, at);
    ASSERT_EQ(so.op, 0x0E);
    Cursor c{so.body};
    const auto op = c.le<uint8_t>();
    const auto start = c.le<uint64_t>();
    const auto length = c.le<uint64_t>();
    for (uint64_t g = start; g < start + length;) {
      Record r = recordAt(file, g);
      EXPECT_EQ(r.op, op) << "group of opcode " << int(op) << " holds opcode " << int(r.op);
      g += 9 + r.body.size();
      summary[op].push_back(std::move(r));
    }
    covered += length;
    at += 9 + so.body.size();
  }
  EXPECT_EQ(covered, summary_offset_start - summary_start);
  EXPECT_EQ(summary[0x03].size(), 1u);
  EXPECT_EQ(summary[0x04].size(), 2u);
  ASSERT_EQ(summary[0x0B].size(), 1u);

  // Statistics.
  Cursor st{summary[0x0B][0].body};
  EXPECT_EQ(st.le<uint64_t>(), 1000u);
  EXPECT_EQ(st.le<uint16_t>(), 1u);
  EXPECT_EQ(st.le<uint32_t>(), 2u);
  st.take(8);  // attachments, metadata
  const auto chunk_count = st.le<uint32_t>();
  EXPECT_EQ(st.le<uint64_t>(), 1000u);
  EXPECT_EQ(st.le<uint64_t>(), 1000u + 10 * 999);
  EXPECT_EQ(chunk_count, summary[0x08].size());
  EXPECT_GT(chunk_count, 3u) << "4 KiB chunks for ~40 KiB of messages";
  EXPECT_EQ(chunk_count, stats.chunks);

  // Each chunk index: its chunk, and message indexes that point at every message in it.
  uint64_t seen = 0;
  uint64_t prev_end = 0;
  for (const auto& rec : summary[0x08]) {
    Cursor c{rec.body};
    const auto start_ns = c.le<uint64_t>();
    const auto end_ns = c.le<uint64_t>();
    const auto chunk_at = c.le<uint64_t>();
    const auto chunk_len = c.le<uint64_t>();
    std::map<uint16_t, uint64_t> index_at;
    Cursor m{c.take(c.le<uint32_t>())};
    while (!m.done()) {
      const auto ch = m.le<uint16_t>();
      index_at[ch] = m.le<uint64_t>();
    }
    const auto index_len = c.le<uint64_t>();
    EXPECT_EQ(c.str(), "");
    const auto compressed = c.le<uint64_t>();
    const auto uncompressed = c.le<uint64_t>();
    EXPECT_TRUE(c.done());
    EXPECT_GT(start_ns, prev_end);
    prev_end = end_ns;

    const Record chunk = recordAt(file, chunk_at);
    ASSERT_EQ(chunk.op, 0x06);
    EXPECT_EQ(9 + chunk.body.size(), chunk_len);
    Cursor k{chunk.body};
    EXPECT_EQ(k.le<uint64_t>(), start_ns);
    EXPECT_EQ(k.le<uint64_t>(), end_ns);
    EXPECT_EQ(k.le<uint64_t>(), uncompressed);
    const auto crc = k.le<uint32_t>();
    EXPECT_EQ(k.str(), "");
    const std::string records(k.take(k.le<uint64_t>()));
    EXPECT_EQ(records.size(), compressed);
    EXPECT_EQ(records.size(), uncompressed);
    EXPECT_EQ(crc, h::crc32(records));

    // The message indexes follow the chunk, one per channel, and cover index_len bytes.
    ASSERT_EQ(index_at.size(), 2u);
    EXPECT_EQ(index_at.begin()->second, chunk_at + chunk_len);
    uint64_t idx_bytes = 0;
    for (const auto& [ch, at] : index_at) {
      const Record mi = recordAt(file, at);
      ASSERT_EQ(mi.op, 0x07);
      idx_bytes += 9 + mi.body.size();
      Cursor e{mi.body};
      EXPECT_EQ(e.le<uint16_t>(), ch);
      Cursor entries{e.take(e.le<uint32_t>())};
      while (!entries.done()) {
        const auto t = entries.le<uint64_t>();
        const auto off = entries.le<uint64_t>();
        const Record msg = recordAt(records, off);
        ASSERT_EQ(msg.op, 0x05);
        Cursor mc{msg.body};
        EXPECT_EQ(mc.le<uint16_t>(), ch);
        const auto seq = mc.le<uint32_t>();
        EXPECT_EQ(mc.le<uint64_t>(), t);
        EXPECT_EQ(t, 1000 + 10 * uint64_t{seq});
        EXPECT_EQ(mc.le<uint64_t>(), t - 100) << "publish_time";
        EXPECT_EQ(std::string(mc.take(msg.body.size() - 22)), R"({"i":)" + std::to_string(seq) + "}");
        EXPECT_EQ(ch, seq % 2 ? 2 : 1);
        EXPECT_TRUE(t >= start_ns && t <= end_ns);
        ++seen;
      }
    }
    EXPECT_EQ(idx_bytes, index_len);
  }
  EXPECT_EQ(seen, 1000u) << "every message reachable through the indexes";
  EXPECT_EQ(stats.per_channel.at(1), 500u);
  EXPECT_EQ(stats.per_channel.at(2), 500u);
}

TEST(HistorianCore, McapWithoutMessagesIsStillAValidFile) {
  const auto [file, stats] = writeSample(0, 4096);
  EXPECT_EQ(stats.chunks, 0u);
  EXPECT_EQ(file.substr(file.size() - 8), kMagic);
  EXPECT_EQ(recordAt(file, file.size() - 8 - 29).op, 0x02);
}

TEST(HistorianCore, McapWriterRefusesUnknownChannelsAndLateSchemas) {
  std::ostringstream out;
  h::McapWriterOptions o;
  o.compression = h::McapCompression::None;
  h::McapWriter w(out, o);
  EXPECT_THROW(w.addChannel(7, "t", "json"), std::invalid_argument);
  const auto c = w.addChannel(0, "t", "json");
  EXPECT_THROW(w.write(c + 1, 0, 1, 1, "{}"), std::invalid_argument);
  w.write(c, 0, 1, 1, "{}");
  EXPECT_THROW(w.addSchema("s", "jsonschema", "{}"), std::invalid_argument);
  w.finish();
  EXPECT_THROW(w.write(c, 0, 2, 2, "{}"), std::invalid_argument);
}

TEST(HistorianCore, McapZstdWithoutLibzstdIsRefusedByName) {
  if (h::bestMcapCompression() == h::McapCompression::Zstd) GTEST_SKIP() << "this build has libzstd";
  std::ostringstream out;
  h::McapWriterOptions o;
  o.compression = h::McapCompression::Zstd;
  try {
    h::McapWriter w(out, o);
    FAIL() << "zstd accepted without libzstd";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("zstd"), std::string::npos) << e.what();
  }
}
