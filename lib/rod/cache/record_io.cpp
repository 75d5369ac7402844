#include "rod/cache/record_io.h"


#include <algorithm>
#include <array>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>

#include <fmt/format.h>
#include <zlib.h>

#include "rod/core/atomic_file.h"
#include "rod/core/check.h"

namespace rod {
namespace {

namespace fs = std::filesystem;

constexpr std::array<std::uint8_t, 4> kBatchMagic = {'R', 'O', 'D', 'B'};
constexpr std::array<std::uint8_t, 5> kFileMagic = {'R', 'O', 'D', 'I', 'C'};
/// Cache file: magic, version, two hashes, description length.
constexpr std::size_t kFileFixedBytes = 5 + 2 + 8 + 8 + 4;
/// The largest cache file load_cache_file() reads.
constexpr std::uint64_t kMaxCacheFileBytes = kFileFixedBytes + kMaxDescriptionBytes + 4 +
                                             std::uint64_t{kMaxCacheFileRecords} * kRecordBytes +
                                             kChecksumBytes;

std::uint32_t crc32_of(std::span<const std::uint8_t> bytes) {
  const uLong start = ::crc32_z(0L, Z_NULL, 0);
  return static_cast<std::uint32_t>(::crc32_z(start, bytes.data(), bytes.size()));
}

/// 64-bit FNV-1a (Fowler, Noll & Vo; IETF draft-eastlake-fnv). Chosen over two CRC-32s
/// (CRC is linear: two of them with different start values are not independent) and over
/// a hashing library (Debian has none that CMake finds cleanly). It guards a cache against
/// accidental reuse, not against an adversary: bundles are addressed by SHA-256 elsewhere.
class Fnv1a64 {
 public:
  void bytes(const void* data, std::size_t size) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < size; ++i) m_hash = (m_hash ^ p[i]) * 0x100000001b3ull;
  }
  void u64(std::uint64_t v) {
    for (int i = 0; i < 8; ++i) {
      const auto byte = static_cast<unsigned char>(v >> (8 * i));
      bytes(&byte, 1);
    }
  }
  std::uint64_t value() const { return m_hash; }

 private:
  std::uint64_t m_hash = 0xcbf29ce484222325ull;
};

/// Little-endian, field by field, whatever the host's byte order and struct padding.
class Writer {
 public:
  explicit Writer(std::vector<std::uint8_t>& out) : m_out(out) {}
  void u8(std::uint8_t v) { m_out.push_back(v); }
  void u16(std::uint16_t v) { uint(v, 2); }
  void u32(std::uint32_t v) { uint(v, 4); }
  void u64(std::uint64_t v) { uint(v, 8); }
  void f32(float v) { u32(std::bit_cast<std::uint32_t>(v)); }
  void vec(const Vec3f& v) {
    f32(v.x);
    f32(v.y);
    f32(v.z);
  }
  // One push_back a byte: GCC 12's -Wstringop-overflow misreads vector::insert here.
  void bytes(std::span<const std::uint8_t> b) {
    for (const std::uint8_t v : b) m_out.push_back(v);
  }

 private:
  void uint(std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) m_out.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  std::vector<std::uint8_t>& m_out;
};

/// Reads what the caller has checked is there: running past the end is a bug.
class Reader {
 public:
  Reader(std::span<const std::uint8_t> data, std::size_t pos) : m_data(data), m_pos(pos) {}
  std::size_t pos() const { return m_pos; }
  std::uint8_t u8() { return static_cast<std::uint8_t>(uint(1)); }
  std::uint16_t u16() { return static_cast<std::uint16_t>(uint(2)); }
  std::uint32_t u32() { return static_cast<std::uint32_t>(uint(4)); }
  std::uint64_t u64() { return uint(8); }
  float f32() { return std::bit_cast<float>(u32()); }
  Vec3f vec() {
    Vec3f v;
    v.x = f32();
    v.y = f32();
    v.z = f32();
    return v;
  }

 private:
  std::uint64_t uint(int n) {
    ROD_CHECK(m_pos + static_cast<std::size_t>(n) <= m_data.size());
    std::uint64_t v = 0;
    for (int i = 0; i < n; ++i) v |= std::uint64_t{m_data[m_pos++]} << (8 * i);
    return v;
  }
  std::span<const std::uint8_t> m_data;
  std::size_t m_pos;
};

void write_record(Writer& w, const IrradianceRecord& r) {
  w.vec(r.position);
  w.vec(r.normal);
  w.f32(r.value.r);
  w.f32(r.value.g);
  w.f32(r.value.b);
  w.f32(r.radius);
  w.vec(r.rot_gradient);
  w.vec(r.trans_gradient);
  w.u16(r.corral);
  w.u8(r.level);
  w.u8(r.reserved);
  w.u32(r.origin);
  w.f32(r.weight);
}

IrradianceRecord read_record(Reader& in) {
  IrradianceRecord r;
  r.position = in.vec();
  r.normal = in.vec();
  r.value.r = in.f32();
  r.value.g = in.f32();
  r.value.b = in.f32();
  r.radius = in.f32();
  r.rot_gradient = in.vec();
  r.trans_gradient = in.vec();
  r.corral = in.u16();
  r.level = in.u8();
  r.reserved = in.u8();
  r.origin = in.u32();
  r.weight = in.f32();
  return r;
}

bool finite(const Vec3f& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

std::string hex(std::span<const std::uint8_t> bytes) {
  std::string s;
  for (const std::uint8_t b : bytes) s += fmt::format("{}{:02x}", s.empty() ? "" : " ", b);
  return s;
}

/// `where` is "in record 3 of 40" or "in the checksum after 40 records" for a cut at
/// `size` bytes of records starting at `first`.
std::string cut_in_records(std::size_t size, std::size_t first, std::uint64_t count) {
  const std::uint64_t whole = (size - first) / kRecordBytes;
  if (whole < count) return fmt::format("in record {} of {}", whole + 1, count);
  return fmt::format("in the checksum after {} records", count);
}

/// The checks common to both formats once the header is read: the size matches `count`
/// records and a checksum exactly, the checksum matches, every record passes check_record().
Expected<std::vector<IrradianceRecord>> read_records(std::span<const std::uint8_t> bytes,
                                                     std::size_t first, std::uint64_t count,
                                                     std::string_view name) {
  const std::size_t size = bytes.size();
  // count <= 2^32 - 1, so the product fits in 64 bits; compare before allocating anything.
  const std::uint64_t end = first + count * kRecordBytes + kChecksumBytes;
  if (size < end) {
    return fail(ErrorCode::invalid_input, fmt::format("{}: truncated at byte {}: {}", name, size,
                                                      cut_in_records(size, first, count)));
  }
  if (size > end) {
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: {} trailing bytes at byte {}, after the checksum of {} records",
                            name, size - end, end, count));
  }
  const std::size_t crc_at = size - kChecksumBytes;
  const std::uint32_t stored = Reader(bytes, crc_at).u32();
  const std::uint32_t computed = crc32_of(bytes.first(crc_at));
  if (stored != computed) {
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: checksum mismatch at byte {}: stored {:08x}, computed {:08x} "
                            "over the bytes before it; the data is corrupt",
                            name, crc_at, stored, computed));
  }
  std::vector<IrradianceRecord> records;
  records.reserve(static_cast<std::size_t>(count));
  Reader in(bytes, first);
  for (std::uint64_t i = 0; i < count; ++i) {
    const std::size_t at = in.pos();
    records.push_back(read_record(in));
    if (auto ok = check_record(records.back()); !ok) {
      return fail(ErrorCode::invalid_input, fmt::format("{}: record {} of {} at byte {}: {}", name,
                                                        i + 1, count, at, ok.error().message));
    }
  }
  return records;
}

/// Checks the magic at byte 0: wrong bytes first, then too few of them.
template <std::size_t N>
Expected<void> check_magic(std::span<const std::uint8_t> bytes,
                           const std::array<std::uint8_t, N>& magic, std::string_view name) {
  const std::size_t have = std::min(bytes.size(), N);
  const std::string expected(magic.begin(), magic.end());
  const auto found = bytes.first(have);
  if (!std::equal(found.begin(), found.end(), magic.begin())) {
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: wrong magic at byte 0: found {}, expected \"{}\"", name,
                            hex(found), expected));
  }
  if (have < N) {
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: truncated at byte {}: in the magic \"{}\"", name, have, expected));
  }
  return {};
}

Expected<void> check_version(std::uint16_t found, std::uint16_t supported, std::size_t at,
                             std::string_view name) {
  if (found == supported) return {};
  return fail(ErrorCode::unsupported,
              fmt::format("{}: format version {} at byte {}, this build reads version {}", name,
                          found, at, supported));
}

Expected<void> need(std::span<const std::uint8_t> bytes, std::size_t end, std::string_view name,
                    std::string_view what) {
  if (bytes.size() >= end) return {};
  return fail(ErrorCode::invalid_input,
              fmt::format("{}: truncated at byte {}: in {}", name, bytes.size(), what));
}

Expected<void> check_description(std::string_view text, std::string_view name) {
  if (text.size() > kMaxDescriptionBytes) {
    return fail(ErrorCode::limit_exceeded,
                fmt::format("{}: description of {} bytes, over the limit of {}", name,
                            text.size(), kMaxDescriptionBytes));
  }
  const auto bad = text.find_first_of(std::string_view("\n\r\0", 3));
  if (bad != std::string_view::npos) {
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: description has a line break or NUL at character {}", name, bad));
  }
  return {};
}

Expected<std::vector<std::uint8_t>> encode_cache_file(const CacheFileHeader& header,
                                                      std::span<const IrradianceRecord> records,
                                                      std::string_view name) {
  if (auto ok = check_description(header.description, name); !ok) return unexpected(ok.error());
  if (records.size() > kMaxCacheFileRecords) {
    return fail(ErrorCode::limit_exceeded,
                fmt::format("{}: {} records, over the limit of {}", name, records.size(),
                            kMaxCacheFileRecords));
  }
  for (std::size_t i = 0; i < records.size(); ++i) {
    if (auto ok = check_record(records[i]); !ok) {
      return fail(ErrorCode::invalid_input, fmt::format("{}: record {} of {}: {}", name, i + 1,
                                                        records.size(), ok.error().message));
    }
  }
  std::vector<std::uint8_t> out;
  out.reserve(kFileFixedBytes + header.description.size() + 4 + records.size() * kRecordBytes +
              kChecksumBytes);
  Writer w(out);
  w.bytes(kFileMagic);
  w.u16(kCacheFileVersion);
  w.u64(header.scene_hash);
  w.u64(header.settings_hash);
  w.u32(static_cast<std::uint32_t>(header.description.size()));
  for (const char c : header.description) w.u8(static_cast<std::uint8_t>(c));
  w.u32(static_cast<std::uint32_t>(records.size()));
  for (const IrradianceRecord& r : records) write_record(w, r);
  w.u32(crc32_of(out));
  return out;
}

/// A description for messages: the header's own, or its hash when it has none.
std::string shown(const std::string& description, std::uint64_t hash) {
  return description.empty() ? fmt::format("settings hash {:016x}", hash) : description;
}

}  // namespace

Expected<void> check_record(const IrradianceRecord& r) {
  const auto bad_vec = [](const char* what, const Vec3f& v) {
    return fail(ErrorCode::invalid_input,
                fmt::format("{} is not finite ({}, {}, {})", what, v.x, v.y, v.z));
  };
  if (!finite(r.position)) return bad_vec("position", r.position);
  if (!finite(r.normal)) return bad_vec("normal", r.normal);
  const double len = std::sqrt(double{r.normal.x} * r.normal.x + double{r.normal.y} * r.normal.y +
                               double{r.normal.z} * r.normal.z);
  if (!(std::abs(len - 1.0) <= kNormalLengthTolerance)) {
    return fail(ErrorCode::invalid_input,
                fmt::format("normal ({}, {}, {}) has length {}, expected 1 within {}", r.normal.x,
                            r.normal.y, r.normal.z, len, kNormalLengthTolerance));
  }
  if (!std::isfinite(r.value.r) || !std::isfinite(r.value.g) || !std::isfinite(r.value.b)) {
    return fail(ErrorCode::invalid_input, fmt::format("value is not finite ({}, {}, {})",
                                                      r.value.r, r.value.g, r.value.b));
  }
  if (!std::isfinite(r.radius) || r.radius < 0.0f) {
    return fail(ErrorCode::invalid_input,
                fmt::format("radius is {}, expected a finite value >= 0", r.radius));
  }
  if (!finite(r.rot_gradient)) return bad_vec("rotational gradient", r.rot_gradient);
  if (!finite(r.trans_gradient)) return bad_vec("translational gradient", r.trans_gradient);
  if (r.level > kMaxRecordLevel) {
    return fail(ErrorCode::invalid_input,
                fmt::format("level is {}, expected at most {}", r.level, kMaxRecordLevel));
  }
  if (!(r.weight > 0.0f && r.weight <= 1.0f)) {
    return fail(ErrorCode::invalid_input,
                fmt::format("weight is {}, expected a value in (0, 1]", r.weight));
  }
  return {};
}

std::vector<std::uint8_t> serialize_batch(std::span<const IrradianceRecord> records) {
  ROD_CHECK(records.size() <= std::numeric_limits<std::uint32_t>::max());
  std::vector<std::uint8_t> out;
  out.reserve(batch_bytes(records.size()));
  Writer w(out);
  w.bytes(kBatchMagic);
  w.u16(kBatchVersion);
  w.u32(static_cast<std::uint32_t>(records.size()));
  for (const IrradianceRecord& r : records) write_record(w, r);
  w.u32(crc32_of(out));
  return out;
}

Expected<std::vector<IrradianceRecord>> deserialize_batch(std::span<const std::uint8_t> bytes) {
  constexpr std::string_view name = "cache batch";
  if (auto ok = check_magic(bytes, kBatchMagic, name); !ok) return unexpected(ok.error());
  if (auto ok = need(bytes, 6, name, "the format version"); !ok) return unexpected(ok.error());
  Reader in(bytes, 4);
  if (auto ok = check_version(in.u16(), kBatchVersion, 4, name); !ok) return unexpected(ok.error());
  if (auto ok = need(bytes, kBatchHeaderBytes, name, "the record count"); !ok)
    return unexpected(ok.error());
  const std::uint32_t count = in.u32();
  return read_records(bytes, kBatchHeaderBytes, count, name);
}

Expected<std::vector<std::uint8_t>> cache_file_bytes(const CacheFileHeader& header,
                                                     std::span<const IrradianceRecord> records) {
  return encode_cache_file(header, records, "cache file");
}

Expected<CacheFileContents> parse_cache_file_bytes(std::span<const std::uint8_t> bytes,
                                                   std::string_view name) {
  if (auto ok = check_magic(bytes, kFileMagic, name); !ok) return unexpected(ok.error());
  if (auto ok = need(bytes, 7, name, "the format version"); !ok) return unexpected(ok.error());
  Reader in(bytes, 5);
  const std::uint16_t version = in.u16();
  if (auto ok = check_version(version, kCacheFileVersion, 5, name); !ok) {
    // An -af file outlives the build that wrote it: say what to do about it.
    Error e = ok.error();
    e.message += version < kCacheFileVersion
                     ? "; it was made by an older RoD: remove it and the cache is made anew"
                     : "; it was made by a newer RoD";
    return unexpected(std::move(e));
  }
  if (auto ok = need(bytes, 23, name, "the scene and settings hashes"); !ok)
    return unexpected(ok.error());
  CacheFileContents file;
  file.header.scene_hash = in.u64();
  file.header.settings_hash = in.u64();
  if (auto ok = need(bytes, kFileFixedBytes, name, "the description length"); !ok)
    return unexpected(ok.error());
  const std::uint32_t length = in.u32();
  if (length > kMaxDescriptionBytes) {
    return fail(ErrorCode::limit_exceeded,
                fmt::format("{}: description length {} at byte 23, over the limit of {}", name,
                            length, kMaxDescriptionBytes));
  }
  const std::size_t count_at = kFileFixedBytes + length;
  if (auto ok = need(bytes, count_at, name, fmt::format("the description ({} bytes)", length)); !ok)
    return unexpected(ok.error());
  if (auto ok = need(bytes, count_at + 4, name, "the record count"); !ok)
    return unexpected(ok.error());
  const std::uint32_t count = Reader(bytes, count_at).u32();
  if (count > kMaxCacheFileRecords) {
    return fail(ErrorCode::limit_exceeded,
                fmt::format("{}: record count {} at byte {}, over the limit of {}", name, count,
                            count_at, kMaxCacheFileRecords));
  }
  // Sizes and checksum first: a corrupt byte reads as corruption, not as a bad field.
  auto records = read_records(bytes, count_at + 4, count, name);
  if (!records) return unexpected(records.error());
  const auto text = bytes.subspan(kFileFixedBytes, length);
  file.header.description.assign(text.begin(), text.end());
  if (auto ok = check_description(file.header.description, name); !ok) {
    return fail(ErrorCode::invalid_input,
                fmt::format("{} (description at byte {})", ok.error().message, kFileFixedBytes));
  }
  file.records = std::move(*records);
  return file;
}

Expected<void> save_cache_file(const fs::path& file, const CacheFileHeader& header,
                               std::span<const IrradianceRecord> records) {
  const std::string name = file.string();
  auto bytes = encode_cache_file(header, records, name);
  if (!bytes) return unexpected(bytes.error());
  return write_bytes_atomically(file, name, *bytes);
}

Expected<std::vector<IrradianceRecord>> load_cache_file(const fs::path& file,
                                                        const CacheFileHeader& expected) {
  const std::string name = file.string();
  std::error_code ec;
  if (fs::is_directory(file, ec))
    return fail(ErrorCode::invalid_input, fmt::format("{}: is a folder, not a cache file", name));
  std::FILE* f = std::fopen(file.c_str(), "rb");
  if (!f) {
    const int e = errno;
    if (e == ENOENT) return fail(ErrorCode::not_found, fmt::format("{}: no such cache file", name));
    return fail(ErrorCode::io, fmt::format("{}: cannot open: {}", name, std::strerror(e)));
  }
  // Grows with the bytes actually read, never with a size the file declares.
  std::vector<std::uint8_t> bytes;
  std::array<std::uint8_t, 1 << 16> chunk;
  std::size_t n = 0;
  while ((n = std::fread(chunk.data(), 1, chunk.size(), f)) > 0 &&
         bytes.size() <= kMaxCacheFileBytes) {
    bytes.insert(bytes.end(), chunk.begin(), chunk.begin() + static_cast<std::ptrdiff_t>(n));
  }
  const bool failed = std::ferror(f) != 0;
  const int saved = errno;
  std::fclose(f);
  if (failed)
    return fail(ErrorCode::io, fmt::format("{}: cannot read: {}", name, std::strerror(saved)));
  if (bytes.size() > kMaxCacheFileBytes) {
    return fail(ErrorCode::limit_exceeded,
                fmt::format("{}: over {} bytes, the limit for a cache file", name,
                            kMaxCacheFileBytes));
  }
  auto contents = parse_cache_file_bytes(bytes, name);
  if (!contents) return unexpected(contents.error());
  const CacheFileHeader& found = contents->header;
  if (found.scene_hash != expected.scene_hash) {
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: cache made for another scene (scene hash {:016x}, this scene's is "
                            "{:016x}; made with {}); delete it or use another -af file",
                            name, found.scene_hash, expected.scene_hash,
                            shown(found.description, found.settings_hash)));
  }
  if (found.settings_hash != expected.settings_hash) {
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: cache made for other ambient settings ({}), not {}; delete it or "
                            "use another -af file",
                            name, shown(found.description, found.settings_hash),
                            shown(expected.description, expected.settings_hash)));
  }
  return std::move(contents->records);
}

Expected<std::uint64_t> hash_scene_files(std::span<const fs::path> files) {
  Fnv1a64 hash;
  std::array<unsigned char, 1 << 16> chunk;
  for (const fs::path& file : files) {
    const std::string name = file.string();
    std::error_code ec;
    if (fs::is_directory(file, ec))
      return fail(ErrorCode::invalid_input, fmt::format("{}: is a folder, not a scene file", name));
    std::FILE* f = std::fopen(file.c_str(), "rb");
    if (!f) {
      const int e = errno;
      if (e == ENOENT)
        return fail(ErrorCode::not_found, fmt::format("{}: no such scene file", name));
      return fail(ErrorCode::io, fmt::format("{}: cannot open: {}", name, std::strerror(e)));
    }
    Fnv1a64 content;
    std::uint64_t size = 0;
    std::size_t n = 0;
    while ((n = std::fread(chunk.data(), 1, chunk.size(), f)) > 0) {
      content.bytes(chunk.data(), n);
      size += n;
    }
    const bool failed = std::ferror(f) != 0;
    const int saved = errno;
    std::fclose(f);
    if (failed) {
      return fail(ErrorCode::io,
                  fmt::format("{}: cannot read: {}", name, std::strerror(saved)));
    }
    // Lengths before variable-size fields: no two lists of files give the same stream.
    const std::string base = file.filename().string();
    hash.u64(base.size());
    hash.bytes(base.data(), base.size());
    hash.u64(size);
    hash.u64(content.value());
  }
  return hash.value();
}

std::uint64_t hash_settings(std::string_view canonical_settings_text) {
  Fnv1a64 hash;
  hash.bytes(canonical_settings_text.data(), canonical_settings_text.size());
  return hash.value();
}

}  // namespace rod
