// rod-server: the scheduler of a RoD farm. Jobs, tiles and results live in --store; a
// scheduler restarted on the same store resumes every unfinished job.
#include <signal.h>

#include <cstdio>
#include <thread>

#include <CLI/CLI.hpp>

#include "farm/grpc_support.h"
#include "rod/core/log.h"
#include "rpc/farm_server.h"
#include "scheduler/scheduler.h"
#include "store/job_store.h"

namespace {

int report(const rod::Error& e) {
  std::fprintf(stderr, "rod-server: error: %s\n", e.message.c_str());
  return rod::exit_status(e);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"RoD's scheduler: hands tiles to workers on demand, keeps jobs in a durable store.", "rod-server"};
  rod::server::ServerConfig config;
  rod::server::SchedulerOptions options;
  std::string store_dir = "rod-store";
  bool insecure = false, no_duplicates = false, quiet = false;
  app.add_option("--listen", config.address, "address to listen on, host:port")->default_val(config.address);
  app.add_option("--store", store_dir, "folder of the job store (SQLite + blobs)")->default_val(store_dir);
  app.add_option("--token", config.token, "require this bearer token of every client and worker");
  app.add_option("--tls-cert", config.tls_cert, "PEM certificate for TLS");
  app.add_option("--tls-key", config.tls_key, "PEM private key for TLS");
  app.add_flag("--insecure", insecure, "allow a non-loopback address without token and TLS");
  app.add_option("--lease-seconds", options.lease_seconds, "a lease not renewed within this is taken back")
      ->default_val(options.lease_seconds)->check(CLI::Range(0.1, 86400.0));
  app.add_option("--heartbeat-seconds", options.heartbeat_seconds, "how often workers renew their leases")
      ->default_val(options.heartbeat_seconds)->check(CLI::Range(0.05, 3600.0));
  app.add_option("--max-tile-failures", options.max_tile_failures, "a tile failing this often fails its job")
      ->default_val(options.max_tile_failures)->check(CLI::Range(1, 1000));
  app.add_flag("--no-duplicates", no_duplicates, "never lease a second copy of a slow tile");
  app.add_option("--max-blob-bytes", config.max_blob_bytes, "largest scene file accepted")
      ->default_val(config.max_blob_bytes);
  app.add_flag("-q,--quiet", quiet, "log errors only");
  CLI11_PARSE(app, argc, argv);
  options.duplicate_slow_tiles = !no_duplicates;
  if (quiet) rod::logger()->set_level(spdlog::level::err);

  if (!rod::farm::loopback_address(config.address) && !insecure &&
      (config.token.empty() || config.tls_cert.empty()))
    return report({rod::ErrorCode::invalid_input,
                   "--listen " + config.address +
                       ": not a loopback address; give --token and --tls-cert/--tls-key (or --insecure)"});

  // Signals are taken by one thread with sigwait, so that shutdown runs outside a handler.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  auto store = rod::server::JobStore::open(store_dir);
  if (!store) return report(store.error());
  auto scheduler = rod::server::Scheduler::open(**store, options, std::filesystem::path(store_dir) / "work");
  if (!scheduler) return report(scheduler.error());
  auto server = rod::server::FarmServer::start(**scheduler, **store, config);
  if (!server) return report(server.error());
  std::printf("rod-server: listening on port %d, store %s\n", (*server)->port(), store_dir.c_str());
  std::fflush(stdout);
  std::thread stopper([&] {
    int sig = 0;
    sigwait(&signals, &sig);
    rod::logger()->info("signal {}: shutting down", sig);
    (*server)->shutdown();
  });
  (*server)->wait();
  stopper.detach();
  return 0;
}
