// The network front alone: codec costs, request round trips over loopback with
// and without other busy clients, and change-event latency from a device update
// to the subscriber. Devices are the fake of tests/server (no kinematics), so the
// numbers are the server's own.
#include <benchmark/benchmark.h>

#include <atomic>
#include <thread>

#include "hexapod/protocol/json_codec.hpp"
#include "hexapod/protocol/text_console.hpp"
#include "test_support.hpp"

namespace {

using hexapod::test::FakeDevice;
using hexapod::test::Json;
using hexapod::test::LineClient;
using hexapod::test::ServerFixture;

void BM_DecodeJsonRead(benchmark::State& state) {
  const std::string line = R"({"id":1,"op":"read","device":"sim/hexapod/m3","attrs":["x","y","z","theta","phi","psi"]})";
  for (auto _ : state) benchmark::DoNotOptimize(hexapod::protocol::decode_line(line, {}));
}
BENCHMARK(BM_DecodeJsonRead);

void BM_ParseTextMove(benchmark::State& state) {
  const std::string line = "move x=1 y=-0.5 z=2 theta=0.01 phi=0 psi=0.02";
  const std::vector<hexapod::dev::CommandInfo> commands = {
      {.name = "MoveTo", .arg = hexapod::dev::ArgType::AxisValues, .verb = "move"}};
  for (auto _ : state) benchmark::DoNotOptimize(hexapod::protocol::decode_line(line, commands));
}
BENCHMARK(BM_ParseTextMove);

void BM_EncodeReadReply(benchmark::State& state) {
  hexapod::protocol::Request request;
  request.id = 1;
  hexapod::protocol::Reply reply = hexapod::protocol::ok_reply(request);
  for (const char* axis : {"x", "y", "z", "theta", "phi", "psi"})
    reply.body["values"][axis] = {{"value", 0.123456}, {"w_value", 0.1}, {"quality", "VALID"}, {"time", 1765000000.123}};
  for (auto _ : state) benchmark::DoNotOptimize(hexapod::protocol::encode_reply(request, reply));
}
BENCHMARK(BM_EncodeReadReply);

// One client's read round trip while `busy` other clients send reads as fast as
// their replies come back.
void BM_ReadRoundTrip(benchmark::State& state) {
  const int busy = static_cast<int>(state.range(0));
  ServerFixture f;
  std::atomic<bool> running{true};
  std::atomic<long> background{0};
  std::vector<std::thread> others;
  for (int i = 0; i < busy; ++i) {
    others.emplace_back([&] {
      LineClient c(f.port());
      while (running.load()) {
        if (c.request(R"({"id":0,"op":"read","attrs":["x"]})").contains("timeout")) break;
        ++background;
      }
    });
  }
  LineClient c(f.port());
  c.request(R"({"id":0,"op":"ping"})");
  for (auto _ : state) {
    const Json reply = c.request(R"({"id":1,"op":"read","attrs":["z"]})");
    if (reply["ok"] != true) state.SkipWithError("no reply");
  }
  running = false;
  for (auto& t : others) t.join();
  state.counters["busy_clients"] = busy;
  state.counters["background_req_per_s"] = benchmark::Counter(static_cast<double>(background.load()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ReadRoundTrip)->Arg(0)->Arg(10)->Arg(50)->UseRealTime()->Unit(benchmark::kMicrosecond);

void BM_TextRoundTrip(benchmark::State& state) {
  ServerFixture f;
  LineClient c(f.port());
  for (auto _ : state) {
    if (c.text("read z").empty()) state.SkipWithError("no reply");
  }
}
BENCHMARK(BM_TextRoundTrip)->UseRealTime()->Unit(benchmark::kMicrosecond);

// From FakeDevice::set() (what a device worker does after an estimate) to the
// change event read by the client.
void BM_ChangeEventLatency(benchmark::State& state) {
  ServerFixture f;
  LineClient c(f.port());
  c.request(R"({"id":1,"op":"subscribe","attr":"z"})");
  c.next_event();
  double value = 0;
  for (auto _ : state) {
    value += 0.001;
    f.device().set("z", value);
    for (;;) {
      const Json event = c.next_event();
      if (event.contains("timeout")) {
        state.SkipWithError("no event");
        break;
      }
      if (event["value"] == value) break;
    }
  }
}
BENCHMARK(BM_ChangeEventLatency)->UseRealTime()->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
