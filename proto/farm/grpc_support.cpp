#include "farm/grpc_support.h"

#include <fstream>
#include <sstream>

namespace rod::farm {

grpc::Status to_status(const Error& error) {
  switch (error.code) {
    case ErrorCode::invalid_input: return {grpc::StatusCode::INVALID_ARGUMENT, error.message};
    case ErrorCode::not_found: return {grpc::StatusCode::NOT_FOUND, error.message};
    case ErrorCode::unsupported: return {grpc::StatusCode::UNIMPLEMENTED, error.message};
    case ErrorCode::limit_exceeded: return {grpc::StatusCode::RESOURCE_EXHAUSTED, error.message};
    case ErrorCode::io: return {grpc::StatusCode::UNAVAILABLE, error.message};
    case ErrorCode::internal: return {grpc::StatusCode::INTERNAL, error.message};
  }
  return {grpc::StatusCode::INTERNAL, error.message};
}

Error from_status(const grpc::Status& status, const std::string& what) {
  ErrorCode code = ErrorCode::io;
  switch (status.error_code()) {
    case grpc::StatusCode::INVALID_ARGUMENT:
    case grpc::StatusCode::FAILED_PRECONDITION:
    case grpc::StatusCode::UNAUTHENTICATED:
    case grpc::StatusCode::PERMISSION_DENIED: code = ErrorCode::invalid_input; break;
    case grpc::StatusCode::NOT_FOUND: code = ErrorCode::not_found; break;
    case grpc::StatusCode::RESOURCE_EXHAUSTED: code = ErrorCode::limit_exceeded; break;
    case grpc::StatusCode::UNIMPLEMENTED: code = ErrorCode::unsupported; break;
    case grpc::StatusCode::INTERNAL: code = ErrorCode::internal; break;
    default: code = ErrorCode::io; break;
  }
  std::string message = status.error_message();
  if (status.error_code() == grpc::StatusCode::UNAVAILABLE && message.empty()) message = "scheduler unavailable";
  if (status.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED) message = "no answer in time (" + message + ")";
  return Error{code, what + ": " + message};
}

Expected<std::string> read_text_file(const std::string& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) return fail(ErrorCode::not_found, file + ": cannot open");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) return fail(ErrorCode::io, file + ": read error");
  return text.str();
}

Expected<std::shared_ptr<grpc::Channel>> make_channel(const ChannelOptions& options) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  args.SetMaxSendMessageSize(64 << 20);
  // Keepalive pings every 20 s (answered within 10 s) on long streams: a worker cut off
  // from its scheduler notices in half a minute and reconnects, instead of waiting on TCP.
  args.SetInt(GRPC_ARG_KEEPALIVE_TIME_MS, 20'000);
  args.SetInt(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, 10'000);
  args.SetInt(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  args.SetInt(GRPC_ARG_HTTP2_MAX_PINGS_WITHOUT_DATA, 0);
  if (options.tls_ca.empty())
    return grpc::CreateCustomChannel(options.address, grpc::InsecureChannelCredentials(), args);
  auto ca = read_text_file(options.tls_ca);
  if (!ca) return fail(ca.error().code, "--tls-ca " + ca.error().message);
  grpc::SslCredentialsOptions ssl;
  ssl.pem_root_certs = *ca;
  return grpc::CreateCustomChannel(options.address, grpc::SslCredentials(ssl), args);
}

void prepare_call(grpc::ClientContext& context, const ChannelOptions& options, std::chrono::milliseconds deadline) {
  context.set_deadline(std::chrono::system_clock::now() + deadline);
  if (!options.token.empty()) context.AddMetadata("authorization", "Bearer " + options.token);
}

Expected<std::shared_ptr<grpc::ServerCredentials>> server_credentials(const std::string& tls_cert,
                                                                      const std::string& tls_key) {
  if (tls_cert.empty() && tls_key.empty()) return grpc::InsecureServerCredentials();
  if (tls_cert.empty() || tls_key.empty())
    return fail(ErrorCode::invalid_input, "--tls-cert and --tls-key: give both or neither");
  auto cert = read_text_file(tls_cert);
  if (!cert) return fail(cert.error().code, "--tls-cert " + cert.error().message);
  auto key = read_text_file(tls_key);
  if (!key) return fail(key.error().code, "--tls-key " + key.error().message);
  grpc::SslServerCredentialsOptions ssl;
  ssl.pem_key_cert_pairs.push_back({*key, *cert});
  return grpc::SslServerCredentials(ssl);
}

grpc::Status check_token(const grpc::ServerContextBase& context, const std::string& token) {
  if (token.empty()) return grpc::Status::OK;
  const auto& metadata = context.client_metadata();
  const auto it = metadata.find("authorization");
  if (it == metadata.end()) return {grpc::StatusCode::UNAUTHENTICATED, "no token (send authorization: Bearer ...)"};
  const std::string given(it->second.data(), it->second.size());
  const std::string expected = "Bearer " + token;
  // Constant time over the expected length, so the comparison does not leak a prefix.
  unsigned char diff = given.size() == expected.size() ? 0 : 1;
  for (std::size_t i = 0; i < expected.size(); ++i)
    diff |= static_cast<unsigned char>(expected[i] ^ (i < given.size() ? given[i] : 0));
  if (diff != 0) return {grpc::StatusCode::UNAUTHENTICATED, "wrong token"};
  return grpc::Status::OK;
}

bool loopback_address(const std::string& address) {
  if (address.rfind("unix:", 0) == 0) return true;
  const std::string host = address.substr(0, address.rfind(':'));
  return host == "localhost" || host == "[::1]" || host.rfind("127.", 0) == 0;
}

}  // namespace rod::farm
