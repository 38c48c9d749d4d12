// JSON reads a device can answer without waiting (dev::Device::read_at_once) are
// answered on the io thread, not behind the device's lane; a device that cannot, or
// an attribute it cannot read at once, is read on the lane as before, and the reply
// is the same bytes either way.
#include <gtest/gtest.h>

#include <condition_variable>

#include "test_support.hpp"

namespace hexapod::test {
namespace {

// The fake device, whose Home waits for the test to open a gate (without holding the
// lock its reads take), and which reads at once every attribute not listed as slow.
class GatedDevice : public FakeDevice {
 public:
  std::optional<dev::Result<dev::AttributeReading>> read_at_once(const std::string& attr) override {
    {
      std::lock_guard lock(gate_mutex_);
      if (!answers_at_once_ || slow_.contains(attr)) return std::nullopt;
      ++read_at_once_;
    }
    return read(attr);
  }
  dev::Result<Json> command(const std::string& name, const Json& arg) override {
    if (name == "Home") {
      std::unique_lock lock(gate_mutex_);
      homing_ = true;
      changed_.notify_all();
      changed_.wait_for(lock, std::chrono::seconds(10), [this] { return open_; });
      homing_ = false;
    }
    return FakeDevice::command(name, arg);
  }

  void answer_at_once(bool answers) {
    std::lock_guard lock(gate_mutex_);
    answers_at_once_ = answers;
  }
  void slow(const std::string& attr) {
    std::lock_guard lock(gate_mutex_);
    slow_.insert(attr);
  }
  bool wait_homing() {
    std::unique_lock lock(gate_mutex_);
    return changed_.wait_for(lock, std::chrono::seconds(10), [this] { return homing_; });
  }
  void open_gate() {
    std::lock_guard lock(gate_mutex_);
    open_ = true;
    changed_.notify_all();
  }
  std::size_t reads_at_once() const {
    std::lock_guard lock(gate_mutex_);
    return read_at_once_;
  }

 private:
  mutable std::mutex gate_mutex_;
  std::condition_variable changed_;
  bool answers_at_once_ = true;
  std::set<std::string> slow_;
  bool homing_ = false;
  bool open_ = false;
  std::size_t read_at_once_ = 0;
};

struct GatedServer {
  GatedServer() {
    registry.add(device);
    server::ServerOptions options;
    options.bind_address = "127.0.0.1";
    options.port = 0;
    server = std::make_unique<server::Server>(registry, options);
    if (auto started = server->start(); !started) throw std::runtime_error(started.error().desc);
  }
  ~GatedServer() {
    device->open_gate();
    server->stop();
    server->wait();
  }
  // Home sent on `mover`, and running: the device's ordinary lane is taken until the gate opens.
  void start_homing(LineClient& mover) {
    mover.send_line(R"({"id":"home","op":"command","name":"Home"})");
    ASSERT_TRUE(device->wait_homing());
  }
  std::shared_ptr<GatedDevice> device = std::make_shared<GatedDevice>();
  dev::Registry registry;
  std::unique_ptr<server::Server> server;
};

TEST(ReadAtOnce, AReadIsAnsweredWhileACommandOfTheSameDeviceRunsOnItsLane) {
  GatedServer s;
  LineClient mover(s.server->port()), reader(s.server->port());
  s.start_homing(mover);
  // On the lane this read would wait behind Home until the gate opens (10 s).
  const Json reply = reader.request(R"({"id":1,"op":"read","attrs":["z","x"]})", 2);
  EXPECT_EQ(reply.value("ok", false), true) << reply.dump();
  EXPECT_EQ(reply["values"]["z"]["value"], 0.0) << reply.dump();
  EXPECT_EQ(s.device->reads_at_once(), 2u);
  s.device->open_gate();
  EXPECT_EQ(mover.next_reply().value("ok", false), true);
}

TEST(ReadAtOnce, ADeviceThatCannotAnswerAtOnceIsReadOnItsLaneInTurn) {
  GatedServer s;
  s.device->answer_at_once(false);
  LineClient mover(s.server->port()), reader(s.server->port());
  s.start_homing(mover);
  reader.send_line(R"({"id":1,"op":"read","attrs":["z"]})");
  EXPECT_FALSE(reader.read_line(0.3).has_value()) << "a read on the lane came before the command ahead of it";
  s.device->open_gate();
  EXPECT_EQ(mover.next_reply().value("ok", false), true);
  EXPECT_EQ(reader.next_reply().value("ok", false), true);
}

TEST(ReadAtOnce, OneAttributeThatCannotBeReadAtOnceSendsTheWholeReadToTheLane) {
  GatedServer s;
  s.device->slow("x");
  LineClient mover(s.server->port()), reader(s.server->port());
  s.start_homing(mover);
  reader.send_line(R"({"id":1,"op":"read","attrs":["z","x"]})");
  EXPECT_FALSE(reader.read_line(0.3).has_value()) << "a read with an attribute slow to read skipped the lane";
  s.device->open_gate();
  const Json reply = reader.next_reply();
  EXPECT_EQ(reply.value("ok", false), true) << reply.dump();
  EXPECT_TRUE(reply["values"].contains("z") && reply["values"].contains("x")) << reply.dump();
}

TEST(ReadAtOnce, TheReplyIsTheSameBytesAtOnceAndOnTheLane) {
  const std::vector<std::string> requests = {
      R"({"id":1,"op":"read","attrs":["z"]})",
      R"({"id":"two","op":"read","attrs":["x","z","x"],"device":"sim/hexapod/m3"})",
      R"({"id":3,"op":"read","attr":"label"})",
      R"({"id":4,"op":"read","attrs":["z","nonsense"]})",
      R"({"id":5,"op":"read","attrs":["theta"]})",
      R"({"op":"read","attrs":["y"]})",
  };
  std::vector<std::string> replies[2];
  for (const bool at_once : {true, false}) {
    GatedServer s;
    s.device->answer_at_once(at_once);
    s.device->set("theta", 0.25);
    s.device->set_broken("y", true);
    LineClient client(s.server->port());
    for (const auto& request : requests) {
      client.send_line(request);
      replies[at_once].push_back(client.read_line().value_or("<timeout>"));
    }
    EXPECT_EQ(s.device->reads_at_once() > 0, at_once);
  }
  ASSERT_EQ(replies[0].size(), replies[1].size());
  for (std::size_t i = 0; i < requests.size(); ++i) EXPECT_EQ(replies[1][i], replies[0][i]) << requests[i];
}

TEST(ReadAtOnce, TextReadsAndReadsOfEveryAttributeTakeTheLane) {
  GatedServer s;
  LineClient client(s.server->port());
  EXPECT_NE(client.text("read z").find("z"), std::string::npos);
  EXPECT_EQ(client.request(R"({"id":1,"op":"read"})").value("ok", false), true);
  EXPECT_EQ(s.device->reads_at_once(), 0u);  // both need the attribute infos, which may wait
}

}  // namespace
}  // namespace hexapod::test
