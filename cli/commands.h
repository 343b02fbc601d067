#pragma once
// Each subcommand registers its options on the CLI11 app and returns what runs it.
#include <CLI/CLI.hpp>

#include <functional>

namespace fathom::cli {

struct Command {
    CLI::App* app = nullptr;
    std::function<int()> run;  ///< returns the exit code; may throw fathom::Error
};

Command add_info(CLI::App& app);
Command add_phantom(CLI::App& app);
Command add_render(CLI::App& app);
Command add_compare(CLI::App& app);
Command add_pack(CLI::App& app);
Command add_unpack(CLI::App& app);
Command add_bench(CLI::App& app);

}  // namespace fathom::cli
