// toonstage recover DIR: finalises takes whose daemon died mid-take (SIGKILL, power cut).
#include <cstdio>
#include <filesystem>
#include <memory>

#include "firmware-host/cli/command.hpp"
#include "firmware-host/daemon/journal.hpp"
#include "firmware-host/daemon/recorder.hpp"

namespace {

using namespace toonstage;

static cli::CommandRegistrar reg(
    "recover", "Finalise unfinished takes (a take folder, or a folder of takes)",
    [](CLI::App& sub) -> cli::Runner {
      auto dir = std::make_shared<std::string>();
      auto video = std::make_shared<std::string>("avi");
      auto no_markers = std::make_shared<bool>(false);
      sub.add_option("DIR", *dir, "A take folder (with journal.tsj) or a folder of takes")
          ->required()
          ->check(CLI::ExistingDirectory);
      sub.add_option("--video", *video, "Toon frames as avi, png or none")
          ->check(CLI::IsMember({"avi", "png", "none"}))
          ->capture_default_str();
      sub.add_flag("--no-markers", *no_markers, "Do not export the raw markers");
      return [dir, video, no_markers] {
        namespace fs = std::filesystem;
        std::vector<fs::path> takes;
        if (fs::exists(fs::path(*dir) / host::kJournalFile)) {
          takes.push_back(*dir);
        } else {
          for (const auto& e : fs::directory_iterator(*dir)) {
            if (e.is_directory() && fs::exists(e.path() / host::kJournalFile))
              takes.push_back(e.path());
          }
        }
        if (takes.empty()) {
          std::fprintf(stderr, "toonstage recover: no unfinished take (journal.tsj) in %s\n",
                       dir->c_str());
          return 1;
        }
        host::FinaliseOptions o;
        o.video = *video;
        o.markers = !*no_markers;
        int failures = 0;
        for (const auto& t : takes) {
          nlohmann::json s;
          const Status st = host::finalise_take(t, o, &s);
          if (!st) {
            std::fprintf(stderr, "toonstage recover: %s: %s\n", t.c_str(), st.message().c_str());
            ++failures;
            continue;
          }
          std::printf("%s: %s\n", t.c_str(), host::describe_finalised(s).c_str());
        }
        return failures == 0 ? 0 : 1;
      };
    });

}  // namespace
