// toonstage recover DIR: finishes takes whose journal the daemon left: a SIGTERM (the daemon
// closes the journal and leaves the finish here), a SIGKILL or a power cut (up to the last
// intact record; past a damaged one it resynchronises on the next). A take whose journal is
// locked is live (a daemon records or finishes it) and is left alone.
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
          if (st.code() == Status::Code::kBusy && takes.size() > 1) {
            std::printf("%s: skipped: %s\n", t.c_str(), st.message().c_str());
            continue;  // a folder of takes: the live one is not an error
          }
          if (!st) {
            std::fprintf(stderr, "toonstage recover: %s: %s\n", t.c_str(), st.message().c_str());
            ++failures;
            continue;
          }
          std::printf("%s: %s\n", t.c_str(), host::describe_finalised(s).c_str());
          if (s["journal"].value("kept", false)) {
            std::printf("%s: journal.tsj kept: its intact records end before its end (%s)\n",
                        t.c_str(), s["journal"].value("tail", std::string()).c_str());
          }
        }
        return failures == 0 ? 0 : 1;
      };
    });

}  // namespace
