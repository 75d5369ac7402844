// rod: the RoD command line. Subcommands: render, diff, flicker, and the farm's.
#include <cstdio>
#include <string>
#include <vector>

#include "commands.h"

namespace {

void usage(std::FILE* to) {
  std::fprintf(to,
               "usage: rod <command> [options]\n"
               "  render SCENE... -o OUT.{exr,hdr,png}   render Radiance/OBJ scenes (rpict options)\n"
               "  diff TEST REFERENCE [--mask M]         compare two images, print JSON metrics\n"
               "  flicker PATTERN --frames A:B [--json]  flicker between consecutive frames\n"
               "  farm SCENE... --workers N -o OUT       render through an embedded farm (local workers)\n"
               "  submit SCENE... --server ADDR          submit a render to a farm; prints the job id\n"
               "  watch JOB | jobs | cancel JOB          follow, list, cancel farm jobs\n"
               "  fetch JOB -o DIR                       fetch a job's images and stats\n"
               "  --version                              print the version\n"
               "Run `rod <command> --help` for a command's options.\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    usage(stderr);
    return 2;
  }
  const std::string command = argv[1];
  const std::vector<std::string> args(argv + 2, argv + argc);
  if (command == "--version" || command == "version") {
    std::printf("rod %s\n", ROD_VERSION);
    return 0;
  }
  if (command == "--help" || command == "-h" || command == "help") {
    usage(stdout);
    return 0;
  }
  if (command == "render") return rod::cli::run_render(args);
  if (command == "diff") return rod::cli::run_diff(args);
  if (command == "flicker") return rod::cli::run_flicker(args);
  if (command == "farm") return rod::cli::run_farm(args);
  if (command == "submit") return rod::cli::run_submit(args);
  if (command == "watch") return rod::cli::run_watch(args);
  if (command == "jobs") return rod::cli::run_jobs(args);
  if (command == "cancel") return rod::cli::run_cancel(args);
  if (command == "fetch") return rod::cli::run_fetch(args);
  std::fprintf(stderr, "rod: error: unknown command \"%s\"\n", command.c_str());
  usage(stderr);
  return 2;
}
