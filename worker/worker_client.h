#pragma once
/// rod-worker's connection to the scheduler: hello, then ask for a tile whenever it has
/// a free slot (demand-driven), with `prefetch` more held ready so that the next tile is
/// there when one ends; render it, send its pixels, renew leases by heartbeat,
/// and in centralised mode send its new irradiance records every `ic_buffer` records and
/// merge what the scheduler sends back. When the scheduler goes away it reconnects with
/// exponential backoff, keeping its jobs' scenes and caches.
#include <atomic>
#include <filesystem>
#include <string>

#include "farm/grpc_support.h"

namespace rod::worker {

struct WorkerConfig {
  farm::ChannelOptions scheduler;
  std::string worker_id;                 ///< empty: host:pid
  int threads = 0;                       ///< render threads; 0: all cores
  /// Leases held beyond the one being rendered, so that the next tile has arrived when one
  /// ends (the scheduler's answer costs about a millisecond, more when the scheduler shares
  /// the workers' cores). A lease not yet begun is taken back for a worker with none.
  /// 0: ask only when idle.
  int prefetch = 1;
  std::filesystem::path cache_dir;       ///< blobs and unpacked bundles
  double max_backoff_seconds = 10;
  /// Stop (return 0) after this many tiles (0: never); for tests and benches.
  std::uint64_t max_tiles = 0;
  /// Stop when the scheduler has been unreachable this long (0: never).
  double give_up_seconds = 0;
  /// Where this worker's CachePeerService listens for distributed jobs (host:port, port
  /// 0: a free one; the host is what peers are told). Empty: no peer service.
  std::string peer_listen = "127.0.0.1:0";
  /// The host:port peers are told to send to instead of peer_listen's (a port mapped by
  /// NAT, a container or a proxy in front of this worker). Empty: peer_listen's host with
  /// the port bound.
  std::string peer_advertise;
  /// TLS of the peer service: this worker's certificate and key (PEM), and the CA the
  /// peers' certificates are checked against (rod-worker: --tls-ca unless given). Empty:
  /// plain TCP (loopback only, unless told --insecure).
  std::string peer_tls_cert, peer_tls_key, peer_tls_ca;
  /// When set: at exit, the worker's counters as JSON (tiles, records made, bytes and
  /// records exchanged with the scheduler and with peers).
  std::filesystem::path stats_file;
};

/// Runs until `stop` is set (or max_tiles / give_up_seconds). Returns an exit status.
int run_worker(const WorkerConfig& config, const std::atomic<bool>& stop);

}  // namespace rod::worker
