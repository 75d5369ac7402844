// rod-worker: renders the tiles a RoD scheduler leases to it, with all its cores.
#include <unistd.h>

#include <csignal>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>
#include <utility>

#include <CLI/CLI.hpp>

#include "rod/core/log.h"
#include "worker_client.h"

namespace {

std::atomic<bool> g_stop{false};

void on_signal(int) { g_stop = true; }

/// HOST:PORT: a host without spaces (a name, an IPv4 address, or an IPv6 one in brackets)
/// and a port in 1..65535.
bool host_and_port(const std::string& address) {
  const auto colon = address.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == address.size() || address.size() - colon > 6) return false;
  const std::string host = address.substr(0, colon);
  if (host.find_first_of(" \t\r\n") != std::string::npos) return false;
  if (host.front() == '[') {
    if (host.size() < 3 || host.back() != ']' || host.find_first_of("[]", 1) != host.size() - 1) return false;
  } else if (host.find_first_of(":[]") != std::string::npos) {
    return false;  // an IPv6 address needs its brackets
  }
  int port = 0;
  for (std::size_t i = colon + 1; i < address.size(); ++i) {
    if (address[i] < '0' || address[i] > '9') return false;
    port = port * 10 + (address[i] - '0');
  }
  return port >= 1 && port <= 65535;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"RoD's worker: asks the scheduler for tiles, renders them, returns their pixels.", "rod-worker"};
  rod::worker::WorkerConfig config;
  config.scheduler.address = "127.0.0.1:7878";
  std::string cache_dir;
  bool quiet = false;
  app.add_option("--server", config.scheduler.address, "scheduler address, host:port")
      ->default_val(config.scheduler.address);
  app.add_option("--token", config.scheduler.token, "bearer token the scheduler requires");
  app.add_option("--tls-ca", config.scheduler.tls_ca, "PEM file of the CA of the scheduler's certificate (TLS)");
  app.add_option("--id", config.worker_id, "worker id (default host:pid)");
  app.add_option("--threads", config.threads, "render threads, 0 = all cores")->default_val(0)->check(CLI::Range(0, 4096));
  app.add_option("--prefetch", config.prefetch,
                 "leases held ready beyond the one being rendered (0: ask only when idle); the scheduler takes "
                 "back one not begun for an idle worker")
      ->default_val(1)->check(CLI::Range(0, 16));
  app.add_option("--cache-dir", cache_dir, "where fetched scene files are kept (default $TMPDIR/rod-worker-UID)");
  app.add_option("--max-tiles", config.max_tiles, "exit after this many tiles (0: never)")->default_val(0);
  app.add_option("--give-up-seconds", config.give_up_seconds, "exit when the scheduler is unreachable this long (0: never)")
      ->default_val(0);
  app.add_option("--peer-listen", config.peer_listen,
                 "distributed cache mode: where this worker's CachePeerService listens, host:port (port 0: any; "
                 "the host is what peers are told); empty: none")
      ->default_val(config.peer_listen);
  app.add_option("--peer-advertise", config.peer_advertise,
                 "distributed cache mode: the host:port peers are told instead of --peer-listen's (a port that "
                 "NAT, a container or a proxy maps to --peer-listen)");
  app.add_option("--peer-tls-cert", config.peer_tls_cert,
                 "PEM certificate of this worker's CachePeerService (TLS; peers are checked against --tls-ca)");
  app.add_option("--peer-tls-key", config.peer_tls_key, "PEM private key of --peer-tls-cert");
  app.add_option("--peer-tls-ca", config.peer_tls_ca, "PEM file of the CA of the peers' certificates (default --tls-ca)");
  bool insecure = false;
  app.add_flag("--insecure", insecure,
               "allow a non-loopback --peer-listen or --peer-advertise without --token and TLS");
  std::string stats;
  app.add_option("--stats", stats, "at exit, write the worker's counters (tiles, records, bytes exchanged) as JSON");
  app.add_flag("-q,--quiet", quiet, "log errors only");
  CLI11_PARSE(app, argc, argv);
  if (config.peer_tls_ca.empty()) config.peer_tls_ca = config.scheduler.tls_ca;
  if (!config.peer_advertise.empty() && (config.peer_listen.empty() || !host_and_port(config.peer_advertise))) {
    std::fprintf(stderr, "rod-worker: error: --peer-advertise %s: %s\n", config.peer_advertise.c_str(),
                 config.peer_listen.empty() ? "there is no peer service (--peer-listen is empty)"
                                            : "expected HOST:PORT with a port in 1..65535");
    return 2;
  }
  // The peer service carries the job's records: off loopback, as the scheduler, only with
  // a token and TLS (the peers' side of it: the farm's CA, to check each other). An
  // advertised address off loopback takes peers' records there (through NAT or a proxy):
  // the same rule.
  for (const auto& [option, address] : {std::pair{"--peer-listen", &config.peer_listen},
                                        std::pair{"--peer-advertise", &config.peer_advertise}}) {
    if (!address->empty() && !rod::farm::loopback_address(*address) && !insecure &&
        (config.scheduler.token.empty() || config.peer_tls_cert.empty() || config.peer_tls_ca.empty())) {
      std::fprintf(stderr,
                   "rod-worker: error: %s %s: not a loopback address; give --token, --tls-ca and "
                   "--peer-tls-cert/--peer-tls-key (or --insecure)\n",
                   option, address->c_str());
      return 2;
    }
  }
  if (quiet) rod::logger()->set_level(spdlog::level::err);
  if (cache_dir.empty()) {
    const char* tmp = std::getenv("TMPDIR");
    cache_dir = std::string(tmp && *tmp ? tmp : "/tmp") + "/rod-worker-" + std::to_string(::getuid());
  }
  config.cache_dir = cache_dir;
  config.stats_file = stats;
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  return rod::worker::run_worker(config, g_stop);
}
