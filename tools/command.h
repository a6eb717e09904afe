// Command registry for the `amloc` binary. A command file does
//
//   namespace {
//   void Setup(CLI::App& app) {
//     auto* sub = app.add_subcommand("quality", "Localization quality of poses");
//     auto opts = std::make_shared<Options>();
//     sub->add_option(...);
//     sub->callback([opts] { Run(*opts); });
//   }
//   }  // namespace
//   AMLOC_REGISTER_COMMAND(quality, 30, Setup);
//
// The callback throws amloc::InputError on bad input (main prints one line
// and exits 2) or cli::Exit{code} to end with a specific exit code.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

namespace amloc::cli {

using SetupFn = void (*)(CLI::App& app);

struct CommandEntry {
  std::string name;
  int order;  // position in `amloc --help`
  SetupFn setup;
};

int RegisterCommand(const char* name, int order, SetupFn setup);
std::vector<CommandEntry> RegisteredCommands();  // sorted by order, name

// Thrown by a command to exit with `code` without an error message.
struct Exit {
  int code;
};

}  // namespace amloc::cli

#define AMLOC_REGISTER_COMMAND(name, order, setup) \
  static const int amloc_cli_registered_##name =   \
      ::amloc::cli::RegisterCommand(#name, order, setup)
