#pragma once
/// What the scheduler, the workers and the client do the same way with gRPC: map
/// rod::Error to a status (one switch, STYLE.md), make channels and server credentials
/// with a bearer token and TLS, and check a call's token.
#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include <grpcpp/grpcpp.h>

#include "rod/core/expected.h"

namespace rod::farm {

/// The farm protocol's revision, in every worker's Hello; a scheduler refuses older
/// workers (RoD's version string alone did not change with the protocol). 2: FlushRecords,
/// TileResult.variance and TileLease.first_sample (--importance adaptive). 3:
/// GuidanceSettings.selective_accuracy and TileLease.records_follow. 4:
/// selective_accuracy an enum with fallback (field 15; 14 keeps protocol 3's bool). 5:
/// TileLease.reach_counts (adaptive passes reach by importance). 6: TileResult.cost
/// (the second pass weighs noise by what a ray costs). 7: IcSettings.direct_relays and
/// direct_pretest (-dr -dp, virtual light sources; an older worker would render without them).
/// 8: IcSettings.medium_* (-me -ma -mg -ms, participating media; likewise).
inline constexpr std::uint32_t kFarmProtocol = 8;

/// INVALID_ARGUMENT bad input, NOT_FOUND, UNIMPLEMENTED unsupported, RESOURCE_EXHAUSTED
/// over a limit, UNAVAILABLE the environment (retry), INTERNAL bugs.
grpc::Status to_status(const Error& error);
/// The error a failed call means to a client, "what: message".
Error from_status(const grpc::Status& status, const std::string& what);

/// How to reach a scheduler (client and worker side).
struct ChannelOptions {
  std::string address;  ///< host:port
  std::string token;    ///< sent as "authorization: Bearer TOKEN"; empty: none
  std::string tls_ca;   ///< PEM file of the CA that signed the server's certificate; empty: plain TCP
};

/// A channel with TLS when tls_ca is set. Errors: the CA file cannot be read.
[[nodiscard]] Expected<std::shared_ptr<grpc::Channel>> make_channel(const ChannelOptions& options);

/// Sets a call's deadline and token.
void prepare_call(grpc::ClientContext& context, const ChannelOptions& options, std::chrono::milliseconds deadline);

/// Server side: TLS credentials from a PEM certificate and key, or insecure ones when both
/// are empty. Errors: a file cannot be read, or only one of the two is given.
[[nodiscard]] Expected<std::shared_ptr<grpc::ServerCredentials>> server_credentials(
    const std::string& tls_cert, const std::string& tls_key);

/// OK when `token` is empty or the call carries "authorization: Bearer <token>";
/// UNAUTHENTICATED otherwise (compared in constant time).
grpc::Status check_token(const grpc::ServerContextBase& context, const std::string& token);

/// True for a listening address only this machine can reach (localhost, 127.x, [::1],
/// unix:). Elsewhere a farm needs a token and TLS unless told --insecure.
bool loopback_address(const std::string& address);

/// Reads a whole (small) file. Errors: not_found, io.
[[nodiscard]] Expected<std::string> read_text_file(const std::string& file);

}  // namespace rod::farm
