#pragma once
/// The scheduler's gRPC front: RenderService, BlobService and WorkerService over one
/// Scheduler and its JobStore, with health checking and server reflection, a bearer
/// token on every call when one is set, and TLS when given a certificate. Used by
/// rod-server, by `rod farm` (in-process) and by the service tests.
#include <cstdint>
#include <memory>
#include <string>

#include "rod/core/expected.h"
#include "scheduler/scheduler.h"
#include "store/job_store.h"

namespace rod::server {

struct ServerConfig {
  std::string address = "127.0.0.1:7878";    ///< host:port; port 0 picks a free one
  std::string token;                         ///< required of every call when set
  std::string tls_cert, tls_key;             ///< PEM files; both or neither
  std::uint64_t max_blob_bytes = 1ull << 30; ///< one uploaded scene file
  int max_message_bytes = 64 << 20;          ///< one gRPC message (a tile's pixels)
};

class FarmServer {
 public:
  /// Starts serving. Errors: the address cannot be bound, credentials cannot be read.
  [[nodiscard]] static Expected<std::unique_ptr<FarmServer>> start(Scheduler& scheduler, JobStore& store,
                                                                   const ServerConfig& config);
  ~FarmServer();  ///< shuts down (open streams are cancelled)
  FarmServer(const FarmServer&) = delete;
  FarmServer& operator=(const FarmServer&) = delete;

  /// The port bound (useful with port 0).
  int port() const;
  /// Stops accepting calls and cancels open streams; returns when all handlers returned.
  void shutdown();
  /// Blocks until shutdown() (from another thread or a signal handler's helper).
  void wait();

  struct Impl;

 private:
  explicit FarmServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> m_impl;
};

}  // namespace rod::server
