#pragma once
/// Distributed cache mode (DESIGN.md): each worker serves CachePeerService and streams
/// its new irradiance records to every other worker of the job. Sending runs on a
/// thread of its own and receiving on gRPC's, with a merge thread between them and the
/// caches, so rendering never waits on the network: it only hands a batch over.
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "rod/cache/irradiance_cache.h"
#include "rod/core/expected.h"

namespace rod::worker {

struct PeerCounters {
  std::atomic<std::uint64_t> batches_sent{0}, records_sent{0}, bytes_sent{0};
  std::atomic<std::uint64_t> batches_received{0}, records_received{0}, bytes_received{0}, records_new{0};
  std::atomic<std::uint64_t> send_failures{0};
};

/// Merges a peer's records into the job's cache; returns how many were new.
using MergeRecords = std::function<std::size_t(const std::string& job_id, std::vector<IrradianceRecord> records)>;

class CachePeers {
 public:
  /// TLS of the peer links: this worker's certificate and key (PEM files; both empty:
  /// plain TCP), and the CA that signed the peers' certificates (empty: plain TCP).
  struct Tls {
    std::string cert, key, ca;
  };
  /// Serves CachePeerService on `listen` (host:port, port 0: a free one). `token`: what
  /// peers must send and what is sent to them (the farm's). Errors: cannot listen, a
  /// certificate or key that cannot be read.
  [[nodiscard]] static Expected<std::unique_ptr<CachePeers>> start(const std::string& listen, std::string token,
                                                                   std::string worker_id, MergeRecords merge,
                                                                   const Tls& tls = {});
  ~CachePeers();
  CachePeers(const CachePeers&) = delete;
  CachePeers& operator=(const CachePeers&) = delete;

  /// host:port the others reach this worker at.
  std::string address() const;
  /// The job's peers now (replacing the list before).
  void set_peers(const std::string& job_id, std::vector<std::string> peers);
  /// Queues a serialised batch for every peer of the job; returns at once.
  void broadcast(const std::string& job_id, std::string batch, std::uint32_t count);
  const PeerCounters& counters() const;

  struct Impl;

 private:
  explicit CachePeers(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> m_impl;
};

}  // namespace rod::worker
