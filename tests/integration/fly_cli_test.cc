// End-to-end tests of `amloc fly` (short simulated flights).
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/test_util.h"

namespace amloc::testing {
namespace {

namespace fs = std::filesystem;

std::string WriteGoals(const TempDir& dir, const std::string& rows) {
  const std::string path = dir.File("goals.csv");
  std::ofstream(path) << "id,tx,ty,tz,qw,qx,qy,qz\n" << rows;
  return path;
}

// The stairs flights below use the exploration memory: without it, seed 1
// (with the accelerometer bias estimated, session 9) goes back and forth
// between a goal-striving target and an exploration target that sees
// nothing new until the time runs out (docs/online.md, "Built-in goals and
// the demo flight").
TEST(FlyCli, ShortFlightWritesTheReportAndLogs) {
  TempDir dir;
  const std::string goals = WriteGoals(dir, "1,1.2,0,1.2,1,0,0,0\n");
  const std::string out = dir.File("flight");
  const CommandResult r =
      RunAmloc("fly --world stairs --goals " + goals +
               " --seed 1 --exploration-memory --max-duration 120 --no-plots --json -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  for (const char* k : {"success", "goals_reached", "collisions", "localization_losses",
                        "exploration_entries", "duration_s", "recoveries", "goal_times_s",
                        "map_keyframes", "map_points", "map_wall_rms_m", "end_reason"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_TRUE(j["success"].get<bool>()) << j["end_reason"];
  EXPECT_EQ(j["goals_reached"], 1);
  EXPECT_EQ(j["goals_total"], 1);
  EXPECT_EQ(j["collisions"], 0);
  EXPECT_LE(j["duration_s"].get<double>(), 120.0 + 10.0);
  EXPECT_GT(j["map_points"].get<int>(), 50);
  EXPECT_LT(j["map_wall_rms_m"].get<double>(), 0.2);
  // The same report on disk, the logs, the snapshots.
  const auto disk = nlohmann::json::parse(ReadFile(out + "/report.json"));
  EXPECT_EQ(disk["duration_s"], j["duration_s"]);
  const std::string ticks = ReadFile(out + "/ticks.csv");
  EXPECT_EQ(ticks.rfind("time,phase,mode,true_x,true_y,true_z,true_yaw,has_estimate,", 0), 0u);
  EXPECT_GT(std::count(ticks.begin(), ticks.end(), '\n'), 100);
  EXPECT_TRUE(fs::exists(out + "/map.amap"));
  EXPECT_TRUE(fs::exists(out + "/octomap.bt"));
  EXPECT_TRUE(fs::exists(out + "/plans.csv"));
  // The final map reads back with the map tools.
  const CommandResult info = RunAmloc("map info " + out + "/map.amap --json");
  ASSERT_EQ(info.exit_code, 0) << info.err;
  EXPECT_EQ(nlohmann::json::parse(info.out)["num_points"], j["map_points"]);
}

TEST(FlyCli, SameSeedSameFlight) {
  TempDir dir;
  for (const char* name : {"a", "b"}) {
    const CommandResult r = RunAmloc("fly --world stairs --seed 5 --max-duration 8 --no-plots -o " +
                                     dir.File(name));
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  EXPECT_EQ(ReadFile(dir.File("a") + "/ticks.csv"), ReadFile(dir.File("b") + "/ticks.csv"));
}

// The ORB back end (rendered images) in the lab turn with the feature
// mode's best planner options. Session 17: it initialised on two frames
// 0.1 m apart and tracked without the IMU, and this flight's estimate
// stood still while the vehicle flew off: position RMSE 6.35 m over the
// 15 s (14.3 m at worst), one loss. Measured now: 0.072 m (0.18 m at
// worst), no loss, initialised at 0.44 m. The same seed gives the same
// ticks with this back end too.
TEST(FlyCli, OrbFlightTracksTheLabTurnAndReproduces) {
  TempDir dir;
  const std::string goals = WriteGoals(dir,
                                       "1,0,0,1.2,0.70710678,0,0,0.70710678\n"
                                       "2,0,0,1.2,0,0,0,1\n");
  nlohmann::json j;
  for (const char* name : {"a", "b"}) {
    const CommandResult r = RunAmloc(
        "fly --world lab --slam orb --seed 1 --goals " + goals +
        " --max-duration 15 --new-keyframe-exploration --min-quality 0.20 --improve-quality 0.25"
        " --final-approach --free-subcells-narrow --no-plots --json -o " + dir.File(name));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    j = nlohmann::json::parse(r.out);
  }
  EXPECT_TRUE(j["initialised"].get<bool>());
  EXPECT_EQ(j["localizer"], "orb");
  EXPECT_EQ(j["localization_losses"], 0);
  EXPECT_EQ(j["collisions"], 0);
  EXPECT_LT(j["position_rmse_m"].get<double>(), 0.15);
  EXPECT_LT(j["init_baseline_m"].get<double>(), 0.6);
  EXPECT_EQ(ReadFile(dir.File("a") + "/ticks.csv"), ReadFile(dir.File("b") + "/ticks.csv"));
}

TEST(FlyCli, BadInputIsOneLineAndNoOutput) {
  TempDir dir;
  const std::string out = dir.File("flight");
  CommandResult r = RunAmloc("fly --world lab --slam sift -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("amloc: error:"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  // A goal with a non-unit quaternion.
  const std::string goals = WriteGoals(dir, "1,1,0,1.2,2,0,0,0\n");
  r = RunAmloc("fly --world lab --goals " + goals + " -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("goals.csv"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world no_such_world -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --link carrier_pigeon -o " + out + " --goals " + goals);
  EXPECT_EQ(r.exit_code, 2);
  // The planner's thresholds and the contradictory pair of rule flags.
  r = RunAmloc("fly --world lab --min-quality 1.5 -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("min_quality"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  // The controller's additions of session 23.
  for (const char* bad : {"--flight-damping -1", "--approach-gain nan"}) {
    r = RunAmloc(std::string("fly --world lab ") + bad + " -o " + out);
    EXPECT_EQ(r.exit_code, 2) << bad;
    EXPECT_NE(r.err.find(std::string(bad).substr(2, 6)), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(out)) << bad;
  }
  // The relocalisation's attitude gate of session 24: an angle, of the
  // feature front end.
  for (const char* bad : {"--reloc-max-rotation -1", "--reloc-max-rotation 180",
                          "--reloc-max-rotation 5 --slam orb", "--reloc-gate-frames 1"}) {
    r = RunAmloc(std::string("fly --world lab ") + bad + " -o " + out);
    EXPECT_EQ(r.exit_code, 2) << bad;
    EXPECT_NE(r.err.find("reloc-"), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_FALSE(fs::exists(out)) << bad;
  }
  // Session 25: the exploration reach (a factor > 1, with the keyframe rule
  // it widens) and the feature SLAM's keyframe rule.
  for (const auto& [bad, name] : std::vector<std::pair<std::string, std::string>>{
           {"--exploration-reach 1 --new-keyframe-exploration", "exploration-reach"},
           {"--exploration-reach -2 --new-keyframe-exploration", "exploration-reach"},
           {"--exploration-reach 2", "exploration-reach"},
           {"--keyframe-distance 0", "keyframe-distance"},
           {"--keyframe-distance nan", "keyframe-distance"},
           {"--keyframe-angle 180", "keyframe-angle"},
           {"--keyframe-angle 10 --slam orb", "keyframe-angle"},
           {"--criterion-threshold 80", "criterion-threshold"},
           {"--or-paper-quality", "or-paper-quality"},
           {"--criterion-threshold inf --quality-source d-opt", "criterion-threshold"}}) {
    r = RunAmloc("fly --world lab " + bad + " -o " + out);
    EXPECT_EQ(r.exit_code, 2) << bad;
    EXPECT_NE(r.err.find(name), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_FALSE(fs::exists(out)) << bad;
  }
  r = RunAmloc("fly --world lab --paper-rules --new-keyframe-exploration -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--paper-rules"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --paper-rules --exploration-memory -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--exploration-memory"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  // The sub-cell scopes are one at a time.
  r = RunAmloc("fly --world lab --free-subcells --free-subcells-narrow -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--free-subcells excludes --free-subcells-narrow"), std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --free-subcells-targets --free-subcells-narrow -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_FALSE(fs::exists(out));
  // The gust damping's wash-out is a positive time, and its start at zero
  // needs the damping on.
  r = RunAmloc("fly --world lab --hold-damping 1 --hold-damping-washout 0 -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--hold-damping-washout"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --hold-damping-from-zero -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--hold-damping-from-zero"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("needs --hold-damping > 0"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  // The scale correction's thresholds.
  r = RunAmloc("fly --world lab --scale-estimation --scale-min-windows 1 -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--scale-min-windows"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --scale-estimation --scale-max-sigma nan -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--scale-max-sigma"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --hold-damping-sigmas 2 -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("needs --hold-damping > 0"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --scale-estimation --scale-max-sigma-per-correction -1 -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--scale-max-sigma-per-correction"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --start-rest-sigmas -1 -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--start-rest-sigmas"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --fix-sigma-good 0 -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--fix-sigma-good"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --navdata speed -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--navdata"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("'speed'"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --navdata altitude --navdata-altitude-sigma nan -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--navdata-altitude-sigma"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --navdata-map height -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--navdata-map: "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("'height'"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --navdata-map altitude --navdata-map-sigma 0 -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--navdata-map-sigma"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --final-approach --final-approach-retry-keyframes -1 -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--final-approach-retry-keyframes"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --final-approach --final-approach-min-ratio 1.5 -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--final-approach-min-ratio"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --final-approach-body-position -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--final-approach-body-position"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --final-approach-min-found 15 -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("needs --final-approach"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --recovery-turn --recovery-turn-yaws 1 -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--recovery-turn-yaws"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --recovery-turn --recovery-turn-dwell 0 -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--recovery-turn-dwell"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --recovery-turn-delay 2 -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("needs --recovery-turn"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --view-carving --view-carving-max-edge 0 -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--view-carving-max-edge"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --view-carving --view-carving-depth-ratio 0.5 -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--view-carving-depth-ratio"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --view-carving-margin 0.5 -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("needs --view-carving"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --slam orb --keyframes-when-good -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--keyframes-when-good"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --imu-consistency-window -1 -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--imu-consistency-window"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunAmloc("fly --world lab --imu-consistency-window 1 --imu-consistency-sigmas 0 -o " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--imu-consistency-sigmas"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
}

TEST(FlyCli, CommandsFileAddsGoalsAndStops) {
  TempDir dir;
  const std::string goals = WriteGoals(dir, "1,1.2,0,1.2,1,0,0,0\n");
  const std::string cmds = dir.File("commands.txt");
  std::ofstream(cmds) << "# client\ngoal 2.0,0,1.4,1,0,0,0\n";
  CommandResult r = RunAmloc("fly --world stairs --goals " + goals + " --commands " + cmds +
                             " --exploration-memory --max-duration 240 --no-plots --json -o " +
                             dir.File("a"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["goals_total"], 2);
  EXPECT_EQ(j["goals_reached"], 2);
  std::ofstream(cmds) << "stop\n";
  r = RunAmloc("fly --world stairs --goals " + goals + " --commands " + cmds +
               " --max-duration 90 --no-plots --json -o " + dir.File("b"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["end_reason"], "stopped by the client");
  EXPECT_FALSE(j["success"].get<bool>());
  EXPECT_LT(j["duration_s"].get<double>(), 10.0);
}

// A client of `amloc fly --control PATH`: connects once the socket exists
// (within 60 s), then sends one line at a time and reads its reply.
class ControlClient {
 public:
  explicit ControlClient(const std::string& path) {
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::strncpy(addr.sun_path, path.c_str(), sizeof(addr.sun_path) - 1);
    for (int i = 0; i < 6000 && fd_ < 0; ++i) {
      const int fd = socket(AF_UNIX, SOCK_STREAM, 0);
      if (connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) == 0) {
        fd_ = fd;
      } else {
        close(fd);
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      }
    }
  }
  ~ControlClient() {
    if (fd_ >= 0) close(fd_);
  }
  bool connected() const { return fd_ >= 0; }
  // Sends `line` and returns the reply line ("" if the connection ended).
  std::string Ask(const std::string& line) {
    const std::string out = line + "\n";
    if (send(fd_, out.data(), out.size(), MSG_NOSIGNAL) != static_cast<ssize_t>(out.size()))
      return "";
    std::string reply;
    char c = 0;
    while (recv(fd_, &c, 1, 0) == 1 && c != '\n') reply += c;
    return reply;
  }

 private:
  int fd_ = -1;
};

// Issue 9: "one at a time over a local control socket, can pause, take over
// or stop at any time". The goal is stairs_upper.csv's (no planner but the
// naive one reaches it: docs/flight-experiments.md) and the flight is paused
// first, so that it cannot end before the client is done (3000 s simulated
// at most).
TEST(FlyCli, ControlSocketPausesTakesOverAndStops) {
  TempDir dir;
  const std::string goals = WriteGoals(dir, "1,7.5,0,2.7,1,0,0,0\n");
  const std::string sock = dir.File("control.sock");
  const std::string out = dir.File("flight");
  std::vector<std::string> replies;
  std::thread client([&] {
    ControlClient c(sock);
    if (!c.connected()) return;
    replies.push_back(c.Ask("pause"));
    // The pause holds from the fly phase on (after the initialisation).
    std::string status;
    for (int i = 0; i < 3000; ++i) {
      status = c.Ask("status");
      if (status.find("\"mode\":\"paused\"") != std::string::npos) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    replies.push_back(status);
    replies.push_back(c.Ask("takeover 0 0 0.2 nan"));
    replies.push_back(c.Ask("takeover 0 0 0.2 0"));
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    replies.push_back(c.Ask("goal 2.0,0,1.4,1,0,0,0"));
    replies.push_back(c.Ask("stop"));
  });
  const CommandResult r = RunAmloc("fly --world stairs --goals " + goals + " --control " + sock +
                                   " --max-duration 3000 --no-plots --json -o " + out);
  client.join();
  ASSERT_EQ(r.exit_code, 0) << r.err;
  ASSERT_EQ(replies.size(), 6u) << r.err;
  EXPECT_EQ(replies[0], "ok");
  const auto status = nlohmann::json::parse(replies[1]);
  EXPECT_EQ(status["mode"], "paused") << replies[1];
  for (const char* k : {"time", "phase", "tracking", "goal_index", "est_position", "quality"})
    EXPECT_TRUE(status.contains(k)) << k;
  EXPECT_NE(replies[2].find("error: "), std::string::npos) << replies[2];
  EXPECT_NE(replies[2].find("yaw_rate"), std::string::npos) << replies[2];
  EXPECT_EQ(replies[3], "ok");
  EXPECT_EQ(replies[4], "ok");
  EXPECT_EQ(replies[5], "ok");
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["end_reason"], "stopped by the client");
  EXPECT_EQ(j["goals_total"], 2);
  // The take-over flew: some ticks in mode takeover, climbing.
  std::ifstream ticks(out + "/ticks.csv");
  std::string line;
  int takeover = 0;
  while (std::getline(ticks, line)) takeover += line.find(",takeover,") != std::string::npos;
  EXPECT_GT(takeover, 0);
  EXPECT_FALSE(fs::exists(sock)) << "the socket file is removed at the end";

  // A path holding another file: one error line, the file kept, no output.
  const std::string notes = dir.File("notes.txt");
  std::ofstream(notes) << "keep\n";
  const CommandResult bad = RunAmloc("fly --world stairs --goals " + goals + " --control " + notes +
                                     " --no-plots -o " + dir.File("none"));
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("not a socket"), std::string::npos) << bad.err;
  EXPECT_TRUE(fs::exists(notes));
  EXPECT_FALSE(fs::exists(dir.File("none")));
}

// `amloc fly` in random world `seed` with every fault on and the planner of
// the batch's paper-q variant, into dir/name: the JSON report and plans.csv.
std::pair<nlohmann::json, std::string> FlyRandomWorld(const TempDir& dir, const std::string& name,
                                                      int seed, const std::string& goals,
                                                      const std::string& extra) {
  const std::string out = dir.File(name);
  const CommandResult r = RunAmloc(
      "fly --world random --seed " + std::to_string(seed) + " --goals " + goals +
      " --slam features --faults all-on --planner paper --new-keyframe-exploration"
      " --min-quality 0.2 --improve-quality 0.25 --no-plots --json " + extra + " -o " + out);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return std::make_pair(nlohmann::json::parse(r.out), ReadFile(out + "/plans.csv"));
}

// Random world 22 of the robustness batch (every fault on), its goal 4 m
// behind the start, facing the room's -x wall, which no keyframe looks at
// when the vehicle arrives from the side. Without the final approach the vehicle
// reaches the goal's position and cannot turn: no yaw step keeps Q >= q_min
// and exploration finds nothing to map there (session 9's batch: timed out
// after 300 s). With it the vehicle turns on its tracking and the goal is
// reached (session 10, the turn of FlightOptions::final_approach_on_tracking).
TEST(FlyCli, FinalApproachOnTrackingReachesAYawExplorationCannot) {
  TempDir dir;
  const std::string goals = WriteGoals(dir, "1,-4,0,1.2,6.123233995736766e-17,0,0,1\n");
  auto fly = [&](const std::string& name, const std::string& extra) {
    return FlyRandomWorld(dir, name, 22, goals, "--max-duration 130 " + extra);
  };
  const auto [without, without_plans] = fly("without", "");
  EXPECT_FALSE(without["success"].get<bool>());
  EXPECT_EQ(without["final_approaches"], 0);
  EXPECT_NE(without_plans.find("turning toward the goal's yaw needs exploration"),
            std::string::npos);
  const auto [with, with_plans] = fly("with", "--final-approach");
  EXPECT_TRUE(with["success"].get<bool>()) << with["end_reason"];
  EXPECT_GE(with["final_approaches"].get<int>(), 1);
  EXPECT_EQ(with["final_approaches_completed"], 1);
  EXPECT_EQ(with["collisions"], 0);
  EXPECT_NE(with_plans.find("final approach on tracking: turn by"), std::string::npos);
}

// Random world 87 of the robustness batch (every fault on), its goal 4 m
// behind the start. The vehicle gets within 1 m of it, and the goal's own
// collision ball still touches cells no ray has crossed (unknown, C = 0.5),
// so goal striving has no candidate; the paper's exploration mask (the
// potential points seen from the path) does not aim behind them, and the
// flight times out. Goal-space exploration aims at the potential points
// whose rays cross those cells; once they are triangulated, their rays make
// the cells free and the goal is reached (session 11).
TEST(FlyCli, GoalSpaceExplorationMapsTheUnknownCellsAroundTheGoal) {
  TempDir dir;
  const std::string goals = WriteGoals(dir, "1,-4,0,1.2,6.123233995736766e-17,0,0,1\n");
  auto fly = [&](const std::string& name, const std::string& extra) {
    return FlyRandomWorld(dir, name, 87, goals, "--final-approach --max-duration 180 " + extra);
  };
  const auto [without, without_plans] = fly("without", "");
  EXPECT_FALSE(without["success"].get<bool>());
  EXPECT_EQ(without["goal_space_plans"], 0);
  EXPECT_EQ(without_plans.find("goal-space"), std::string::npos);
  const auto [with, with_plans] = fly("with", "--goal-space-exploration");
  EXPECT_TRUE(with["success"].get<bool>()) << with["end_reason"];
  EXPECT_GE(with["goal_space_plans"].get<int>(), 1);
  EXPECT_EQ(with["collisions"], 0);
  EXPECT_NE(with_plans.find("unknown cells in the goal's ball"), std::string::npos);
  EXPECT_NE(with_plans.find("potential points behind them"), std::string::npos);
}

// The plain stairs (Sec. VI-E), seed 1, the goal 1.2 m above the upper level:
// the forward camera's rays leave the goal's ball unknown, so no planner
// that checks collisions reaches it (sessions 4-21); view carving frees the
// cones in front of the end wall's marks, and the goal is reached.
TEST(FlyCli, ViewCarvingReachesThePlainStairsGoal) {
  TempDir dir;
  auto fly = [&](const std::string& name, const std::string& extra) {
    const std::string out = dir.File(name);
    const CommandResult r = RunAmloc(
        "fly --world stairs --goals " + std::string(AMLOC_SOURCE_DIR) +
        "/datasets/goals/stairs_upper.csv --seed 1 --slam features --planner paper"
        " --new-keyframe-exploration --min-quality 0.2 --improve-quality 0.25 --final-approach"
        " --free-subcells-narrow --free-size 1.2,1.6,2 --max-duration 120 --no-plots --json " +
        extra + " -o " + out);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return nlohmann::json::parse(r.out);
  };
  const auto without = fly("without", "");
  EXPECT_FALSE(without["success"].get<bool>());
  EXPECT_EQ(without["view_carved_cells"], 0);
  const auto with = fly("with", "--view-carving");
  EXPECT_TRUE(with["success"].get<bool>()) << with["end_reason"];
  EXPECT_EQ(with["collisions"], 0);
  EXPECT_GT(with["view_carved_cells"].get<int64_t>(), 10000);
}

// `--preset NAME` is its options (docs/online.md, "Presets"; spelled out
// here as the docs give them): the same flight tick for tick; an option on
// the command line wins over the preset's, and an option that excludes one
// of the preset's (--free-subcells against --free-subcells-narrow) drops it.
TEST(FlyCli, PresetIsItsOptionsAndTheCommandLineWins) {
  TempDir dir;
  int n = 0;
  auto ticks = [&](const std::string& args) {
    const std::string out = dir.File("flight" + std::to_string(n++));
    const CommandResult r = RunAmloc(
        "fly --world stairs --goals " + std::string(AMLOC_SOURCE_DIR) +
        "/datasets/goals/stairs_upper_low.csv --seed 2 --free-size 1.2,1.6,2 --max-duration 30"
        " --no-plots " + args + " -o " + out);
    EXPECT_EQ(r.exit_code, 0) << args << ": " << r.err;
    return ReadFile(out + "/ticks.csv");
  };
  const std::string calibrated =
      "--planner paper --new-keyframe-exploration --min-quality 0.20 --improve-quality 0.25"
      " --final-approach";
  const std::string recommended = ticks("--preset recommended");
  // report.json's command line flies it again.
  {
    const auto report = nlohmann::json::parse(ReadFile(dir.File("flight0") + "/report.json"));
    std::string line = report["command_line"].get<std::string>();
    ASSERT_EQ(line.rfind("amloc fly --preset recommended ", 0), 0u) << line;
    EXPECT_NE(line.find(" --view-carving"), std::string::npos) << line;
    const std::string out = " --output " + dir.File("flight0");
    ASSERT_NE(line.find(out), std::string::npos) << line;
    line.replace(line.find(out), out.size(), " --output " + dir.File("again"));
    EXPECT_EQ(RunAmloc(line.substr(6)).exit_code, 0);
    EXPECT_EQ(ReadFile(dir.File("again") + "/ticks.csv"), recommended);
  }
  EXPECT_EQ(recommended,
            ticks(calibrated + " --free-subcells-narrow --final-approach-retry-keyframes 2"
                  " --final-approach-min-ratio 0.4 --final-approach-body-position"
                  " --recovery-turn --keyframes-when-good --view-carving --flight-damping 1"
                  " --scale-estimation"));
  const std::string preset = ticks("--preset calibrated");
  EXPECT_NE(preset, recommended);
  const std::string stricter = ticks("--preset calibrated --min-quality 0.3");
  EXPECT_NE(stricter, preset);
  EXPECT_EQ(stricter,
            ticks("--planner paper --new-keyframe-exploration --min-quality 0.3"
                  " --improve-quality 0.25 --final-approach --free-subcells-narrow"));
  EXPECT_EQ(ticks("--preset calibrated --free-subcells"),
            ticks(calibrated + " --free-subcells"));
  // A name that is no preset, and the rules a preset's extensions contradict.
  for (const char* bad : {"--preset fastest", "--preset recommended --paper-rules"}) {
    const std::string out = dir.File("bad");
    const CommandResult r = RunAmloc(std::string("fly --world lab ") + bad + " -o " + out);
    EXPECT_EQ(r.exit_code, 2) << bad;
    EXPECT_NE(r.err.find("--preset"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(out)) << bad;
  }
}

// The 360 degree turn in the textured lab, seed 1 (seed 2 before session
// 20's fix of the final approach at the goal's position): the first goal's yaw
// (+90 deg) is unmapped, and the turn on tracking loses its points (fewer
// than 30 found) on the way, and no plan finds a safe pose from there. The
// vehicle then flies back to the yaw where the approach started, where Q was
// what the planner asks for, before the loop plans again (without the
// return it hovered at Q 0.004 for the rest of the 600 s).
TEST(FlyCli, FinalApproachThatLosesItsPointsFliesBackWhereItStarted) {
  TempDir dir;
  const std::string out = dir.File("flight");
  const CommandResult r = RunAmloc(
      "fly --world " + std::string(AMLOC_SOURCE_DIR) + "/datasets/worlds/lab_rich.yaml" + " --goals " +
      std::string(AMLOC_SOURCE_DIR) + "/datasets/goals/lab_360.csv" +
      " --seed 1 --slam features --planner paper --new-keyframe-exploration --min-quality 0.2"
      " --improve-quality 0.25 --final-approach --max-duration 12 --no-plots --json -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_GE(j["final_approaches"].get<int>(), 2);
  EXPECT_EQ(j["collisions"], 0);
  const std::string events = j["events"].dump();
  EXPECT_NE(events.find("no safe pose from where it ended: back to where it started"),
            std::string::npos);
  // The return is flown to its end and the next cycle plans from there.
  const std::string plans = ReadFile(out + "/plans.csv");
  // Every row has the header's 16 fields, the free-text trigger ("final
  // approach: tracking good, 21 found") and reason included.
  std::stringstream lines(plans);
  for (std::string line; std::getline(lines, line);)
    EXPECT_EQ(std::count(line.begin(), line.end(), ','), 15) << line;
  const size_t back = plans.find("final approach: back where it started");
  ASSERT_NE(back, std::string::npos);
  // That cycle's current Q (the 13th field) is back above q_min.
  const size_t line_start = plans.rfind('\n', back) + 1;
  std::stringstream row(plans.substr(line_start, plans.find('\n', back) - line_start));
  std::string field;
  for (int k = 0; k < 13 && std::getline(row, field, ','); ++k) {
  }
  EXPECT_GE(std::stod(field), 0.2) << plans.substr(line_start, 200);
}

TEST(FlyCli, HelpNamesTheOptions) {
  const CommandResult r = RunAmloc("fly --help");
  ASSERT_EQ(r.exit_code, 0);
  for (const char* k : {"--world", "--goals", "--link", "--seed", "--slam", "--planner",
                        "--realtime", "--max-duration", "--dry-run", "--commands",
                        "--quality-source", "--min-quality", "--improve-quality",
                        "--paper-rules", "--new-keyframe-exploration", "--exploration-memory",
                        "--final-approach"})
    EXPECT_NE(r.out.find(k), std::string::npos) << k;
}

}  // namespace
}  // namespace amloc::testing
