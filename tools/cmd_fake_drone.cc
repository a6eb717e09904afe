// `amloc fake-drone tello|mavlink`: the fake Tello or fake autopilot of the
// tests on 127.0.0.1, so the real links (`amloc fly --link ...`) can be tried
// without hardware. See docs/links.md.
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "amloc/core/error.h"
#include "amloc/online/fake_autopilot.h"
#include "amloc/online/fake_tello.h"
#include "amloc/online/mavlink_codec.h"
#include "command.h"

namespace amloc::cli {
namespace {

std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop = true; }

struct FakeDroneCliOptions {
  std::string kind;
  std::string bind = "127.0.0.1";
  int port = -1;         // -1: the kind's default
  int client_port = -1;  // tello: state port; mavlink: GCS port
  double drop = 0.0;
  uint64_t seed = 1;
  double silent_after = -1.0;
  double silent_for = -1.0;
  double duration = 0.0;
  double status_every = 1.0;
  double auto_land = 15.0;
  double heading = 0.0;
  std::string flavour = "px4";
};

void Check(const FakeDroneCliOptions& o) {
  if (o.kind != "tello" && o.kind != "mavlink") {
    throw InputError("KIND", "", "kind", "expected tello or mavlink, got '" + o.kind + "'");
  }
  if (!(o.drop >= 0.0 && o.drop < 1.0)) throw InputError("--drop", "", "drop", "must be in [0, 1)");
  if (o.port > 65535 || o.client_port > 65535) {
    throw InputError("--port/--client-port", "", "port", "must be in 0..65535");
  }
  if (o.flavour != "px4" && o.flavour != "ardupilot") {
    throw InputError("--flavour", "", "flavour", "expected px4 or ardupilot");
  }
  if (!(o.status_every > 0)) throw InputError("--status-every", "", "status_every", "must be > 0");
  if (!(o.auto_land > 0)) throw InputError("--auto-land", "", "auto_land", "must be > 0");
}

void PrintLine(const nlohmann::json& j) {
  std::printf("%s\n", j.dump().c_str());
  std::fflush(stdout);
}

void Run(const FakeDroneCliOptions& o) {
  Check(o);
  std::unique_ptr<online::FakeTello> tello;
  std::unique_ptr<online::FakeAutopilot> autopilot;
  std::string error;
  int port = 0;
  if (o.kind == "tello") {
    online::FakeTelloOptions f;
    f.bind_host = o.bind;
    f.command_port = o.port >= 0 ? o.port : 8889;
    f.state_port = o.client_port >= 0 ? o.client_port : 8890;
    f.drop_fraction = o.drop;
    f.seed = o.seed;
    f.auto_land_s = o.auto_land;
    tello = std::make_unique<online::FakeTello>(f);
    if (!tello->Start(&error)) throw InputError("--port", "", "port", error);
    port = tello->command_port();
  } else {
    online::FakeAutopilotOptions f;
    f.bind_host = o.bind;
    f.port = o.port >= 0 ? o.port : 14580;
    f.gcs_port = o.client_port >= 0 ? o.client_port : 14540;
    f.px4 = o.flavour == "px4";
    f.drop_fraction = o.drop;
    f.seed = o.seed;
    f.yaw0_ned = o.heading;
    autopilot = std::make_unique<online::FakeAutopilot>(f);
    if (!autopilot->Start(&error)) throw InputError("--port", "", "port", error);
    port = autopilot->port();
  }
  PrintLine({{"event", "listening"},
             {"kind", o.kind},
             {"host", o.bind},
             {"port", port},
             {"flavour", o.kind == "mavlink" ? o.flavour : "tello"}});
  g_stop = false;
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  const auto start = std::chrono::steady_clock::now();
  double next_status = o.status_every;
  bool silent = false;
  auto status_json = [&](double t) {
    nlohmann::json j{{"event", "status"}, {"t", t}, {"silent", silent}};
    if (tello) {
      const online::FakeTelloPose p = tello->pose();
      j["flying"] = p.flying;
      j["position"] = {p.position.x(), p.position.y(), p.position.z()};
      j["yaw"] = p.yaw;
      j["commands"] = tello->received().size();
      j["auto_lands"] = tello->auto_lands();
    } else {
      const online::FakeAutopilotStatus s = autopilot->status();
      j["armed"] = s.armed;
      j["ever_armed"] = s.ever_armed;
      j["mode"] = s.mode;
      j["position_ned"] = {s.position_ned.x(), s.position_ned.y(), s.position_ned.z()};
      j["yaw_ned"] = s.yaw_ned;
      j["setpoints"] = s.setpoints;
      j["vision_estimates"] = s.vision_estimates;
      j["offboard_losses"] = s.offboard_losses;
    }
    return j;
  };
  double t = 0.0;
  while (!g_stop) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    t = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const bool want_silent = o.silent_after >= 0 && t >= o.silent_after &&
                             (o.silent_for < 0 || t < o.silent_after + o.silent_for);
    if (want_silent != silent) {
      silent = want_silent;
      if (tello) tello->set_silent(silent);
      if (autopilot) autopilot->set_silent(silent);
      PrintLine({{"event", silent ? "silent" : "talking"}, {"t", t}});
    }
    if (t >= next_status) {
      PrintLine(status_json(t));
      next_status += o.status_every;
    }
    if (o.duration > 0 && t >= o.duration) break;
  }
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  nlohmann::json summary = status_json(t);
  summary["event"] = "summary";
  if (tello) {
    summary["received"] = tello->received();
    tello->Stop();
  } else {
    nlohmann::json commands = nlohmann::json::object();
    for (const auto& [id, n] : autopilot->status().commands) commands[std::to_string(id)] = n;
    summary["commands"] = commands;
    autopilot->Stop();
  }
  PrintLine(summary);
}

void Setup(CLI::App& app) {
  auto* sub = app.add_subcommand(
      "fake-drone", "Run a fake Tello or a fake MAVLink autopilot on 127.0.0.1 (no hardware)");
  sub->footer(
      "The fakes of the link tests, as a server: try `amloc fly --link ...` without a drone.\n"
      "tello: answers the SDK 2.0 text commands on --port (default 8889), streams state at\n"
      "10 Hz to --client-port (default 8890) of whoever sent `command`, flies rc/go commands\n"
      "as a point (first order), auto-lands after --auto-land s without commands. No video.\n"
      "mavlink: a PX4 (or --flavour ardupilot) autopilot on --port (default 14580) sending\n"
      "to 127.0.0.1:--client-port (default 14540, the offboard port) and to whoever talks to\n"
      "it: HEARTBEAT 1 Hz, LOCAL_POSITION_NED + ATTITUDE 30 Hz, ACKs, OFFBOARD/GUIDED, hold\n"
      "when setpoints stop (PX4: below 2 Hz).\n"
      "Both drop --drop of the packets (seeded) and can go silent (--silent-after S, for\n"
      "--silent-for S) to try the links' fail-safes. Stdout: JSON lines (listening, status\n"
      "every --status-every s, silent/talking, summary at the end). Ctrl-C or --duration ends.\n\n"
      "Examples:\n"
      "  amloc fake-drone tello &\n"
      "  amloc fly --link tello --drone-host 127.0.0.1 --dry-run ...\n"
      "  amloc fake-drone mavlink --flavour ardupilot --drop 0.1 --duration 60\n"
      "  amloc fake-drone tello --port 9000 --client-port 9001 --silent-after 20 --silent-for 5");
  auto o = std::make_shared<FakeDroneCliOptions>();
  sub->add_option("KIND", o->kind, "tello or mavlink")->required();
  sub->add_option("--bind", o->bind, "Address to listen on")->capture_default_str();
  sub->add_option("--port", o->port, "Our UDP port (tello: 8889, mavlink: 14580; 0: ephemeral)");
  sub->add_option("--client-port", o->client_port,
                  "Where we send (tello: state port 8890; mavlink: GCS/offboard port 14540)");
  sub->add_option("--flavour", o->flavour, "mavlink: px4 or ardupilot")->capture_default_str();
  sub->add_option("--heading", o->heading, "mavlink: initial heading (rad, clockwise from north)")
      ->capture_default_str();
  sub->add_option("--drop", o->drop, "Fraction of packets dropped, both ways")
      ->capture_default_str();
  sub->add_option("--seed", o->seed, "Seed of the packet drops")->capture_default_str();
  sub->add_option("--auto-land", o->auto_land,
                  "tello: auto-land after this long without commands (s)")
      ->capture_default_str();
  sub->add_option("--silent-after", o->silent_after,
                  "Go silent after this many seconds (<0: never)");
  sub->add_option("--silent-for", o->silent_for, "Stay silent this long (s; <0: for good)");
  sub->add_option("--duration", o->duration, "Stop after this many seconds (0: until Ctrl-C)")
      ->capture_default_str();
  sub->add_option("--status-every", o->status_every, "Status line period (s)")
      ->capture_default_str();
  sub->callback([o] { Run(*o); });
}

}  // namespace
}  // namespace amloc::cli

AMLOC_REGISTER_COMMAND(fake_drone, 96, amloc::cli::Setup);
