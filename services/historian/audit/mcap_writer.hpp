#pragma once
// A small MCAP (https://mcap.dev/spec, major version 0) writer for `cstr-historian export --mcap`:
// chunked messages with message indexes, and a summary section (schemas, channels, chunk indexes,
// statistics, summary offsets) so that viewers can seek. Written from the spec because Debian has
// no MCAP library. No DDS, no SQLite: bytes in, bytes out.
#include <cstdint>
#include <map>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

namespace cstr::historian {

enum class McapCompression { None, Zstd };

/// Zstd when this build found libzstd (CSTR_HAVE_ZSTD), None otherwise.
[[nodiscard]] McapCompression bestMcapCompression() noexcept;

/// CRC-32 (ISO-HDLC, as zlib), the checksum MCAP uses; `crc` continues a running value.
[[nodiscard]] uint32_t crc32(std::string_view bytes, uint32_t crc = 0) noexcept;

struct McapWriterOptions {
  std::string profile;  // "" = no well-known profile
  std::string library = "cstr-historian";
  uint64_t chunk_bytes = 1024 * 1024;  // a chunk is closed once its records exceed this
  McapCompression compression = bestMcapCompression();
};

struct McapStatistics {
  uint64_t messages = 0;
  uint32_t chunks = 0;
  uint64_t start_ns = 0, end_ns = 0;  // log_time of the first and last message
  std::map<uint16_t, uint64_t> per_channel;
};

class McapWriter {
 public:
  /// Writes the magic and the header at once; `out` must outlive the writer.
  McapWriter(std::ostream& out, McapWriterOptions o);
  McapWriter(const McapWriter&) = delete;
  McapWriter& operator=(const McapWriter&) = delete;

  /// Ids start at 1 (0 means "no schema" in MCAP). Schemas and channels go into the data section
  /// before any chunk and again into the summary.
  uint16_t addSchema(std::string_view name, std::string_view encoding, std::string_view data);
  uint16_t addChannel(uint16_t schema_id, std::string_view topic, std::string_view message_encoding,
                      const std::map<std::string, std::string>& metadata = {});
  /// log_time and publish_time in ns since 1970 UTC. Throws std::invalid_argument for an unknown
  /// channel or a call after finish().
  void write(uint16_t channel_id, uint32_t sequence, uint64_t log_time, uint64_t publish_time, std::string_view data);
  /// Closes the open chunk, writes data end, the summary, the footer and the closing magic.
  void finish();

  [[nodiscard]] const McapStatistics& statistics() const noexcept { return stats_; }

 private:
  struct ChunkIndex {
    uint64_t start_ns, end_ns, offset, length, index_length, compressed, uncompressed;
    std::map<uint16_t, uint64_t> index_offsets;
    std::string compression;
  };
  void flushChunk();
  void emit(std::string_view bytes);

  std::ostream& out_;
  McapWriterOptions opts_;
  uint64_t pos_ = 0;  // bytes written so far: the offsets of chunk and summary records
  bool finished_ = false;
  std::vector<std::string> schema_records_, channel_records_;  // as written, for the summary
  std::map<uint16_t, uint16_t> channel_schema_;
  // The open chunk: its records, and per channel (timestamp, offset in the records).
  std::string chunk_;
  uint64_t chunk_start_ = 0, chunk_end_ = 0;
  std::map<uint16_t, std::vector<std::pair<uint64_t, uint64_t>>> chunk_index_;
  std::vector<ChunkIndex> chunk_indexes_;
  McapStatistics stats_;
};

}  // namespace cstr::historian
