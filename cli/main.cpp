// fathom: CPU direct volume rendering for CT and MR. Subcommands live in cmd_*.cpp.
#include "commands.h"
#include "options.h"

#include <fathom/core/error.h>
#include <fathom/core/temp_files.h>

#include <cstdio>
#include <exception>
#include <new>
#include <string>

int main(int argc, char** argv) {
    using namespace fathom::cli;
    set_command_line(argc, argv);
    // Ctrl-C or kill during a long pack or render leaves no temporary file behind.
    fathom::install_temp_file_cleanup();
    CLI::App app{"fathom: a CPU direct volume renderer for medical CT and MR"};
    app.require_subcommand(1, 1);
    app.set_version_flag("--version", "fathom 0.1.0");
    std::vector<Command> commands = {add_info(app), add_phantom(app), add_render(app),
                                     add_compare(app), add_pack(app),    add_unpack(app),
                                     add_bench(app)};
    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForAllHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForVersion& e) {
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        // One line in the same form as every other error, naming the subcommand when there is
        // one, then where to look; exit code 2 (usage).
        std::string where = "fathom";
        for (const Command& c : commands)
            if (c.app->count() > 0) where += " " + c.app->get_name();
        std::fprintf(stderr, "%s: error: %s\nRun '%s --help' for the options.\n", where.c_str(), e.what(),
                     where.c_str());
        return kUsage;
    }
    for (const Command& c : commands) {
        if (!c.app->parsed()) continue;
        try {
            return c.run();
        } catch (const fathom::Error& e) {
            std::fprintf(stderr, "fathom %s: error: %s\n", c.app->get_name().c_str(), e.what());
            return exit_code_for(e);
        } catch (const std::bad_alloc&) {
            // What the user can lower: the pool and the frame, where the command has them.
            const std::string name = c.app->get_name();
            const char* hint = name == "render" || name == "bench"
                                   ? "lower --budget or --size, or free memory"
                                   : "free memory and run it again";
            std::fprintf(stderr, "fathom %s: error: out of memory; %s\n", name.c_str(), hint);
            return kFailure;
        } catch (const std::exception& e) {
            std::fprintf(stderr, "fathom %s: error: %s\n", c.app->get_name().c_str(), e.what());
            return kFailure;
        }
    }
    return kUsage;
}
