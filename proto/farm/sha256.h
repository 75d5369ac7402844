#pragma once
/// SHA-256 (OpenSSL's libcrypto) of bundle files and result blobs, as lower-case hex.
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>

#include "rod/core/expected.h"

namespace rod::farm {

std::string sha256_hex(std::span<const std::uint8_t> bytes);
/// Errors: not_found, io.
[[nodiscard]] Expected<std::string> sha256_file(const std::filesystem::path& file);
/// Exactly 64 lower-case hex digits.
bool valid_sha256(std::string_view text);

}  // namespace rod::farm
