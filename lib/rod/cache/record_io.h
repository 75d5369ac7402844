#pragma once
/// Irradiance-cache record I/O: binary batches (what farm workers exchange) and the cache
/// file (Radiance's -af ambient file; our own format). Both are little-endian and written
/// field by field, so they read the same on any machine; both end in a CRC-32 (zlib).
///
/// Batch layout (all integers little-endian, floats IEEE-754 binary32):
///   offset  size  field
///        0     4  magic "RODB"
///        4     2  format version (kBatchVersion)
///        6     4  record count n
///       10  76 n  records (kRecordBytes each, layout below)
///  10+76 n     4  CRC-32 of bytes [0, 10 + 76 n)
///
/// Record layout (76 bytes, offsets within the record):
///    0 position xyz (3 f32)   12 normal xyz (3 f32)   24 value rgb (3 f32)
///   36 radius (f32)           40 rot_gradient (3 f32) 52 trans_gradient (3 f32)
///   64 corral (u16)           66 level (u8)           67 reserved (u8)
///   68 origin (u32)           72 weight (f32)
///
/// Version 2 added the weight (version 1 had 72-byte records): a version-1 file is
/// refused, since its records' weights are unknown and the cache must be remade.
///
/// Cache file layout:
///   offset  size  field
///        0     5  magic "RODIC"
///        5     2  format version (kCacheFileVersion)
///        7     8  scene hash (u64)
///       15     8  settings hash (u64)
///       23     4  description length d (u32, <= kMaxDescriptionBytes)
///       27     d  description (text, no line breaks)
///     27+d     4  record count n (u32, <= kMaxCacheFileRecords)
///     31+d  76 n  records (the batch's record layout)
/// 31+d+76 n    4  CRC-32 of everything before it
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "rod/cache/irradiance_record.h"
#include "rod/core/expected.h"

namespace rod {

inline constexpr std::size_t kRecordBytes = 76;
inline constexpr std::size_t kBatchHeaderBytes = 10;
inline constexpr std::size_t kChecksumBytes = 4;
inline constexpr std::uint16_t kBatchVersion = 2;
inline constexpr std::uint16_t kCacheFileVersion = 2;
/// The description is one short line for people (e.g. the ambient settings).
inline constexpr std::size_t kMaxDescriptionBytes = 4096;
/// 16.7 million records, 1.3 GB: far more than a Radiance ambient file of a large scene.
inline constexpr std::uint32_t kMaxCacheFileRecords = 1u << 24;
/// Highest ambient level a record may carry (Radiance's -ab stops long before).
inline constexpr std::uint8_t kMaxRecordLevel = 32;
/// A unit normal read from outside may be off by this much in length (float rounding).
inline constexpr double kNormalLengthTolerance = 1e-3;

/// Why `r` may not enter a cache, or nothing: a non-finite float, a normal whose length is
/// off 1 by more than kNormalLengthTolerance, a negative or non-finite radius, a level
/// over kMaxRecordLevel, or a weight outside (0, 1]. The message names the field and the
/// values ("radius is -1"). Readers refuse such records; the cache should refuse to insert
/// them too.
[[nodiscard]] Expected<void> check_record(const IrradianceRecord& r);

/// Size in bytes of serialize_batch() for `count` records.
constexpr std::size_t batch_bytes(std::size_t count) {
  return kBatchHeaderBytes + count * kRecordBytes + kChecksumBytes;
}

/// The batch encoding of `records` (layout above). Does not check the records: a batch
/// holding a record that check_record() refuses is refused whole by deserialize_batch().
/// At most 2^32 - 1 records (a larger span is a bug).
[[nodiscard]] std::vector<std::uint8_t> serialize_batch(std::span<const IrradianceRecord> records);

/// Decodes a batch. Errors (invalid_input, unsupported for another version) name the byte
/// offset: "cache batch: truncated at byte 1234: in record 17 of 40". Never allocates more
/// than the bytes given can hold, whatever count they declare; refuses trailing bytes.
[[nodiscard]] Expected<std::vector<IrradianceRecord>> deserialize_batch(
    std::span<const std::uint8_t> bytes);

/// What a cache file was made for. A cache is reused only for the same scene and settings.
struct CacheFileHeader {
  std::uint64_t scene_hash = 0;     ///< hash_scene_files() of the scene's files
  std::uint64_t settings_hash = 0;  ///< hash_settings() of the canonical ambient settings
  /// One human-readable line written into the file and quoted in errors, e.g. the ambient
  /// settings "-aa 0.1 -ad 1024 -as 512 -ar 64 -ab 2". At most kMaxDescriptionBytes.
  std::string description;
};

/// A cache file's contents.
struct CacheFileContents {
  CacheFileHeader header;
  std::vector<IrradianceRecord> records;
};

/// The cache-file encoding (layout above). Errors: limit_exceeded for a description over
/// kMaxDescriptionBytes or more than kMaxCacheFileRecords records; invalid_input for a
/// description with a line break or NUL, or a record that check_record() refuses.
[[nodiscard]] Expected<std::vector<std::uint8_t>> cache_file_bytes(
    const CacheFileHeader& header, std::span<const IrradianceRecord> records);

/// Decodes a cache file's bytes (the parser of load_cache_file(), exposed for the fuzzer).
/// `name` starts every message: "office.amb: truncated at byte 27: ...". Does not compare
/// the hashes with anything.
[[nodiscard]] Expected<CacheFileContents> parse_cache_file_bytes(
    std::span<const std::uint8_t> bytes, std::string_view name);

/// Writes `records` to `file` atomically: a temporary file in the same folder, synced, then
/// renamed over `file`. On any error (io: missing folder, disk full; or the errors of
/// cache_file_bytes()) no partial or temporary file remains and an old `file` is untouched.
[[nodiscard]] Expected<void> save_cache_file(const std::filesystem::path& file,
                                             const CacheFileHeader& header,
                                             std::span<const IrradianceRecord> records);

/// Reads the records of `file`. A missing file fails with ErrorCode::not_found (the
/// caller starts an empty cache). A file made for another scene or other settings than
/// `expected` fails with invalid_input, saying which differs and quoting both
/// descriptions; a truncated or corrupt file with invalid_input naming the byte offset.
[[nodiscard]] Expected<std::vector<IrradianceRecord>> load_cache_file(
    const std::filesystem::path& file, const CacheFileHeader& expected);

/// A 64-bit FNV-1a hash of the scene's files, in the order given: for each, its file name
/// (not its folder, so a moved scene keeps its cache), its size and a hash of its content.
/// Errors: not_found for a missing file, io when one cannot be read.
[[nodiscard]] Expected<std::uint64_t> hash_scene_files(
    std::span<const std::filesystem::path> files);

/// The 64-bit FNV-1a hash of `canonical_settings_text` (the settings that change cache
/// records, written in one canonical order by the caller).
[[nodiscard]] std::uint64_t hash_settings(std::string_view canonical_settings_text);

}  // namespace rod
