#include "audit/mcap_writer.hpp"

#include <array>
#include <limits>
#include <stdexcept>

#ifdef CSTR_HAVE_ZSTD
#include <zstd.h>
#endif

namespace cstr::historian {

namespace {
constexpr std::string_view kMagic{"\x89MCAP0\r\n", 8};

enum Op : uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kStatistics = 0x0B,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

// Little-endian primitives of the spec: integers, String (u32 length + bytes), Bytes of a record
// that ends the record (no prefix) and Map/Array (u32 byte length + entries).
void u8(std::string& b, uint8_t v) { b.push_back(static_cast<char>(v)); }
template <class T>
void le(std::string& b, T v) {
  for (std::size_t i = 0; i < sizeof(T); ++i)
    b.push_back(static_cast<char>((static_cast<uint64_t>(v) >> (8 * i)) & 0xFF));
}
void str(std::string& b, std::string_view s) {
  if (s.size() > std::numeric_limits<uint32_t>::max()) throw std::length_error("mcap: string longer than 4 GiB");
  le<uint32_t>(b, static_cast<uint32_t>(s.size()));
  b.append(s);
}
void prefixed32(std::string& b, const std::string& body) { str(b, body); }
std::string record(uint8_t op, const std::string& content) {
  std::string r;
  r.reserve(content.size() + 9);
  u8(r, op);
  le<uint64_t>(r, content.size());
  r += content;
  return r;
}

std::string zstd([[maybe_unused]] const std::string& raw) {
#ifdef CSTR_HAVE_ZSTD
  std::string out(ZSTD_compressBound(raw.size()), '\0');
  // Level 3 is zstd's default: most of the size gain at a fraction of the time of higher levels.
  const std::size_t n = ZSTD_compress(out.data(), out.size(), raw.data(), raw.size(), 3);
  if (ZSTD_isError(n)) throw std::runtime_error(std::string("mcap: zstd: ") + ZSTD_getErrorName(n));
  out.resize(n);
  return out;
#else
  throw std::invalid_argument("mcap: compression = zstd, but this build has no libzstd; allowed: none");
#endif
}
}  // namespace

McapCompression bestMcapCompression() noexcept {
#ifdef CSTR_HAVE_ZSTD
  return McapCompression::Zstd;
#else
  return McapCompression::None;
#endif
}

uint32_t crc32(std::string_view bytes, uint32_t crc) noexcept {
  static const auto table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  crc = ~crc;
  for (unsigned char ch : bytes) crc = table[(crc ^ ch) & 0xFF] ^ (crc >> 8);
  return ~crc;
}

McapWriter::McapWriter(std::ostream& out, McapWriterOptions o) : out_(out), opts_(std::move(o)) {
  if (opts_.compression == McapCompression::Zstd && bestMcapCompression() != McapCompression::Zstd)
    throw std::invalid_argument("mcap: compression = zstd, but this build has no libzstd; allowed: none");
  emit(kMagic);
  std::string h;
  str(h, opts_.profile);
  str(h, opts_.library);
  emit(record(kHeader, h));
}

void McapWriter::emit(std::string_view bytes) {
  out_.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out_) throw std::runtime_error("mcap: write failed after " + std::to_string(pos_) + " bytes");
  pos_ += bytes.size();
}

uint16_t McapWriter::addSchema(std::string_view name, std::string_view encoding, std::string_view data) {
  if (finished_ || !chunk_indexes_.empty() || !chunk_.empty())
    throw std::invalid_argument("mcap: schemas are added before the first message");
  const auto id = static_cast<uint16_t>(schema_records_.size() + 1);
  std::string c;
  le<uint16_t>(c, id);
  str(c, name);
  str(c, encoding);
  str(c, data);
  schema_records_.push_back(record(kSchema, c));
  emit(schema_records_.back());
  return id;
}

uint16_t McapWriter::addChannel(uint16_t schema_id, std::string_view topic, std::string_view message_encoding,
                                const std::map<std::string, std::string>& metadata) {
  if (finished_ || !chunk_indexes_.empty() || !chunk_.empty())
    throw std::invalid_argument("mcap: channels are added before the first message");
  if (schema_id > schema_records_.size())
    throw std::invalid_argument("mcap: schema id " + std::to_string(schema_id) + " unknown; allowed: 0.." +
                                std::to_string(schema_records_.size()));
  const auto id = static_cast<uint16_t>(channel_records_.size() + 1);
  std::string c;
  le<uint16_t>(c, id);
  le<uint16_t>(c, schema_id);
  str(c, topic);
  str(c, message_encoding);
  std::string m;
  for (const auto& [k, v] : metadata) {
    str(m, k);
    str(m, v);
  }
  prefixed32(c, m);
  channel_records_.push_back(record(kChannel, c));
  channel_schema_[id] = schema_id;
  emit(channel_records_.back());
  return id;
}

void McapWriter::write(uint16_t channel_id, uint32_t sequence, uint64_t log_time, uint64_t publish_time,
                       std::string_view data) {
  if (finished_) throw std::invalid_argument("mcap: write after finish");
  if (!channel_schema_.count(channel_id))
    throw std::invalid_argument("mcap: channel id " + std::to_string(channel_id) + " unknown; allowed: 1.." +
                                std::to_string(channel_records_.size()));
  if (chunk_.empty()) chunk_start_ = chunk_end_ = log_time;
  chunk_start_ = std::min(chunk_start_, log_time);
  chunk_end_ = std::max(chunk_end_, log_time);
  chunk_index_[channel_id].emplace_back(log_time, chunk_.size());
  u8(chunk_, kMessage);
  le<uint64_t>(chunk_, 2 + 4 + 8 + 8 + data.size());
  le<uint16_t>(chunk_, channel_id);
  le<uint32_t>(chunk_, sequence);
  le<uint64_t>(chunk_, log_time);
  le<uint64_t>(chunk_, publish_time);
  chunk_.append(data);
  if (stats_.messages == 0) stats_.start_ns = stats_.end_ns = log_time;
  stats_.start_ns = std::min(stats_.start_ns, log_time);
  stats_.end_ns = std::max(stats_.end_ns, log_time);
  ++stats_.messages;
  ++stats_.per_channel[channel_id];
  if (chunk_.size() >= opts_.chunk_bytes) flushChunk();
}

void McapWriter::flushChunk() {
  if (chunk_.empty()) return;
  // Uncompressed chunks are written from chunk_ itself: no copy of the records.
  std::string zipped;
  std::string_view packed = chunk_;
  if (opts_.compression != McapCompression::None) packed = zipped = zstd(chunk_);
  ChunkIndex ci{};
  ci.start_ns = chunk_start_;
  ci.end_ns = chunk_end_;
  ci.offset = pos_;
  ci.compression = opts_.compression == McapCompression::Zstd ? "zstd" : "";
  ci.compressed = packed.size();
  ci.uncompressed = chunk_.size();
  std::string c;
  le<uint64_t>(c, chunk_start_);
  le<uint64_t>(c, chunk_end_);
  le<uint64_t>(c, chunk_.size());
  le<uint32_t>(c, crc32(chunk_));
  str(c, ci.compression);
  le<uint64_t>(c, packed.size());
  std::string head;
  u8(head, kChunk);
  le<uint64_t>(head, c.size() + packed.size());
  head += c;
  ci.length = head.size() + packed.size();
  emit(head);
  emit(packed);
  // Message indexes follow their chunk, one per channel, so a reader can seek inside the chunk
  // without scanning it.
  const uint64_t index_start = pos_;
  for (const auto& [channel, entries] : chunk_index_) {
    std::string m;
    le<uint16_t>(m, channel);
    std::string arr;
    for (const auto& [t, off] : entries) {
      le<uint64_t>(arr, t);
      le<uint64_t>(arr, off);
    }
    prefixed32(m, arr);
    ci.index_offsets[channel] = pos_;
    emit(record(kMessageIndex, m));
  }
  ci.index_length = pos_ - index_start;
  chunk_indexes_.push_back(std::move(ci));
  ++stats_.chunks;
  chunk_.clear();
  chunk_index_.clear();
}

void McapWriter::finish() {
  if (finished_) return;
  flushChunk();
  finished_ = true;
  std::string de;
  le<uint32_t>(de, 0);  // data section CRC: 0 = not computed (the chunks carry their own)
  emit(record(kDataEnd, de));

  // Summary: one group per record kind, each group's place in a summary offset record.
  const uint64_t summary_start = pos_;
  std::string summary;
  struct Group {
    uint8_t op;
    uint64_t start, length;
  };
  std::vector<Group> groups;
  auto group = [&](uint8_t op, const std::vector<std::string>& records) {
    if (records.empty()) return;
    const uint64_t start = summary_start + summary.size();
    for (const auto& r : records) summary += r;
    groups.push_back({op, start, summary_start + summary.size() - start});
  };
  group(kSchema, schema_records_);
  group(kChannel, channel_records_);
  std::vector<std::string> cis;
  for (const auto& ci : chunk_indexes_) {
    std::string c;
    le<uint64_t>(c, ci.start_ns);
    le<uint64_t>(c, ci.end_ns);
    le<uint64_t>(c, ci.offset);
    le<uint64_t>(c, ci.length);
    std::string m;
    for (const auto& [channel, off] : ci.index_offsets) {
      le<uint16_t>(m, channel);
      le<uint64_t>(m, off);
    }
    prefixed32(c, m);
    le<uint64_t>(c, ci.index_length);
    str(c, ci.compression);
    le<uint64_t>(c, ci.compressed);
    le<uint64_t>(c, ci.uncompressed);
    cis.push_back(record(kChunkIndex, c));
  }
  group(kChunkIndex, cis);
  std::string st;
  le<uint64_t>(st, stats_.messages);
  le<uint16_t>(st, static_cast<uint16_t>(schema_records_.size()));
  le<uint32_t>(st, static_cast<uint32_t>(channel_records_.size()));
  le<uint32_t>(st, 0);  // attachments
  le<uint32_t>(st, 0);  // metadata
  le<uint32_t>(st, stats_.chunks);
  le<uint64_t>(st, stats_.start_ns);
  le<uint64_t>(st, stats_.end_ns);
  std::string counts;
  for (const auto& [channel, n] : stats_.per_channel) {
    le<uint16_t>(counts, channel);
    le<uint64_t>(counts, n);
  }
  prefixed32(st, counts);
  group(kStatistics, {record(kStatistics, st)});

  const uint64_t summary_offset_start = summary_start + summary.size();
  for (const auto& g : groups) {
    std::string so;
    u8(so, g.op);
    le<uint64_t>(so, g.start);
    le<uint64_t>(so, g.length);
    summary += record(kSummaryOffset, so);
  }
  // The footer's CRC covers the summary, the summary offsets and the footer up to the CRC itself.
  std::string footer;
  u8(footer, kFooter);
  le<uint64_t>(footer, 8 + 8 + 4);
  le<uint64_t>(footer, summary_start);
  le<uint64_t>(footer, summary_offset_start);
  le<uint32_t>(footer, crc32(footer, crc32(summary)));
  emit(summary);
  emit(footer);
  emit(kMagic);
  out_.flush();
}

}  // namespace cstr::historian
