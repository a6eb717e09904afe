// amloc: active monocular localization toolkit, one binary with subcommands.
#include <cstdio>
#include <exception>
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>

#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "command.h"

int main(int argc, char** argv) {
  CLI::App app{
      "amloc: active monocular localization for camera drones.\n"
      "Map files store cam_from_world (COLMAP's convention); poses on the command\n"
      "line and in pose files are world_from_cam: camera centre and camera-to-world\n"
      "rotation, --pose tx,ty,tz,qw,qx,qy,qz, CSV header id,tx,ty,tz,qw,qx,qy,qz.",
      "amloc"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "amloc 0.1.0");
  bool verbose = false;
  app.add_flag("-v,--verbose", verbose, "Log progress (INFO) to stderr");
  for (const auto& cmd : amloc::cli::RegisteredCommands()) cmd.setup(app);
  // Logging must be configured before any subcommand callback runs.
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-v" || a == "--verbose") verbose = true;
  }
  amloc::InitLogging(argv[0], verbose);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  } catch (const amloc::cli::Exit& e) {
    return e.code;
  } catch (const amloc::InputError& e) {
    std::fflush(stdout);
    std::cerr << "amloc: error: " << e.what() << std::endl;
    return 2;
  } catch (const amloc::InternalError& e) {
    std::fflush(stdout);
    std::cerr << "amloc: internal error: " << e.what() << std::endl;
    return 3;
  } catch (const std::exception& e) {
    std::fflush(stdout);
    std::cerr << "amloc: error: " << e.what() << std::endl;
    return 1;
  }
  return 0;
}
