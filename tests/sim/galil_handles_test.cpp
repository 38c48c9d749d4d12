// GalilHandles on its own: the one pool of 8 handles that TCP and UDP share, the output
// each handle queues (messages joined into datagrams, each data record a datagram of its
// own) and DR's schedule (Galil's DR: a record every period, the first at once; the
// stream stops when its handle closes). ../shared/spec/galil-dmc.md, docs/galil.md.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "hexapod/sim/galil_handles.hpp"

namespace hexapod::sim {
namespace {

using Kind = GalilHandleKind;

TEST(GalilHandles, OpensTheLowestFreeHandleOfOnePoolOfEightSharedByTcpAndUdp) {
  GalilHandles handles;
  EXPECT_EQ(handles.open(Kind::tcp), 0);
  EXPECT_EQ(handles.open(Kind::udp), 1);
  for (int h = 2; h < 8; ++h) EXPECT_EQ(handles.open(h % 2 ? Kind::udp : Kind::tcp), h);
  EXPECT_FALSE(handles.open(Kind::tcp).has_value()) << "a ninth handle";
  EXPECT_FALSE(handles.open(Kind::udp).has_value());
  EXPECT_EQ(handles.kind(1), Kind::udp);
  EXPECT_EQ(handles.kind(2), Kind::tcp);

  handles.close(1);
  EXPECT_FALSE(handles.is_open(1));
  EXPECT_FALSE(handles.kind(1).has_value());
  EXPECT_EQ(handles.open(Kind::tcp), 1) << "the freed handle is the lowest free one";
  EXPECT_EQ(handles.kind(1), Kind::tcp);
  EXPECT_FALSE(handles.is_open(-1));
  EXPECT_FALSE(handles.is_open(8));
}

TEST(GalilHandles, AReopenedHandleStartsWithNoInputAndNoOutput) {
  GalilHandles handles;
  const int h = *handles.open(Kind::tcp);
  handles.input(h).partial = "TP";
  handles.input(h).downloading = true;
  handles.push_text(h, "hello");
  handles.close(h);
  ASSERT_EQ(handles.open(Kind::udp), h);
  EXPECT_EQ(handles.input(h).partial, "");
  EXPECT_FALSE(handles.input(h).downloading);
  EXPECT_EQ(handles.output_size(h), 0u);
}

TEST(GalilHandles, MessagesJoinIntoOneDatagramUpTo1472BytesAndEachRecordIsADatagramOfItsOwn) {
  GalilHandles handles;
  const int h = *handles.open(Kind::udp);
  handles.push_text(h, "one\r\n");
  handles.push_text(h, "two\r\n");
  handles.push_record(h, std::string(370, 'R'));
  handles.push_text(h, "three\r\n");
  handles.push_text(h, std::string(GalilHandles::kMessageDatagramBytes, 'x'));  // too long to join
  EXPECT_EQ(handles.output_size(h), 5u + 5u + 370u + 7u + GalilHandles::kMessageDatagramBytes);
  const std::vector<std::string> datagrams = handles.take_datagrams(h);
  ASSERT_EQ(datagrams.size(), 4u);
  EXPECT_EQ(datagrams[0], "one\r\ntwo\r\n");
  EXPECT_EQ(datagrams[1], std::string(370, 'R'));
  EXPECT_EQ(datagrams[2], "three\r\n");
  EXPECT_EQ(datagrams[3].size(), GalilHandles::kMessageDatagramBytes);
  EXPECT_EQ(handles.output_size(h), 0u);
  EXPECT_TRUE(handles.take_datagrams(h).empty());
  EXPECT_EQ(GalilHandles::kMessageDatagramBytes, 1500u - 20u - 8u) << "one Ethernet frame's UDP payload";
}

TEST(GalilHandles, TakeOutputJoinsThePiecesInOrderAndEmptiesTheQueue) {
  GalilHandles handles;
  const int h = *handles.open(Kind::tcp);
  handles.push_text(h, "a");
  handles.push_record(h, "RR");
  handles.push_text(h, "b");
  EXPECT_EQ(handles.take_output(h), "aRRb");
  EXPECT_EQ(handles.take_output(h), "");
  EXPECT_EQ(handles.take_output(5), "") << "a handle that is not open has no output";
}

TEST(GalilHandles, AFullQueueDropsNewOutputUntilTheReaderTakesIt) {
  GalilHandles handles;
  const int h = *handles.open(Kind::udp);
  handles.push_text(h, std::string(GalilHandles::kMaxOutputBytes + 1, 'x'));
  ASSERT_TRUE(handles.output_full(h));
  handles.push_text(h, "lost");
  handles.push_record(h, "lost");
  EXPECT_EQ(handles.output_size(h), GalilHandles::kMaxOutputBytes + 1);
  (void)handles.take_output(h);
  EXPECT_FALSE(handles.output_full(h));
  handles.push_record(h, "kept");
  EXPECT_EQ(handles.take_output(h), "kept");
}

// Records streamed up to sample `now`, as the emulator's clock drives them.
int stream(GalilHandles& handles, std::int64_t now) {
  int encoded = 0;
  handles.stream_records(now, [&] {
    ++encoded;
    return std::string("R");
  });
  return encoded;
}

TEST(GalilHandles, DrQueuesARecordEveryPeriodTheFirstAtOnce) {
  GalilHandles handles;
  const int h = *handles.open(Kind::udp);
  handles.start_records(h, 4, 100);  // DR 4: every 4 samples
  EXPECT_EQ(handles.record_handle(), h);
  EXPECT_EQ(stream(handles, 100), 1) << "the first record goes at once";
  for (std::int64_t now = 101; now < 104; ++now) EXPECT_EQ(stream(handles, now), 0) << now;
  EXPECT_EQ(stream(handles, 104), 1);
  EXPECT_EQ(stream(handles, 112), 2) << "the records of 108 and 112";
  EXPECT_EQ(handles.take_datagrams(h).size(), 4u);
  handles.stop_records();  // DR0
  EXPECT_FALSE(handles.record_handle().has_value());
  EXPECT_EQ(stream(handles, 200), 0);
}

TEST(GalilHandles, AFullQueueLosesRecordsNotTheSchedule) {
  GalilHandles handles;
  const int h = *handles.open(Kind::udp);
  handles.start_records(h, 2, 0);
  handles.push_text(h, std::string(GalilHandles::kMaxOutputBytes + 1, 'x'));
  EXPECT_EQ(stream(handles, 4), 0) << "records of 0, 2 and 4 dropped, not encoded";
  (void)handles.take_output(h);
  EXPECT_EQ(stream(handles, 5), 0) << "the next record is still due at 6";
  EXPECT_EQ(stream(handles, 6), 1);
}

TEST(GalilHandles, ClosingTheStreamedHandleStopsTheStream) {
  GalilHandles handles;
  const int h = *handles.open(Kind::udp);
  handles.start_records(h, 2, 0);
  handles.close(h);
  EXPECT_FALSE(handles.record_handle().has_value());
  ASSERT_EQ(handles.open(Kind::udp), h);
  EXPECT_EQ(stream(handles, 10), 0) << "a new connection on the same letter gets no records";
  EXPECT_EQ(handles.output_size(h), 0u);
}

TEST(GalilHandles, ACloseByCommandTellsTheTransportAPlainCloseDoesNot) {
  GalilHandles handles;
  std::vector<int> told;
  handles.on_closed_by_command([&](int handle) { told.push_back(handle); });
  const int a = *handles.open(Kind::tcp);
  const int b = *handles.open(Kind::udp);
  handles.close(a);  // the transport's own close (a TCP connection that ended)
  handles.close_by_command(b);  // IHB=>-1
  EXPECT_EQ(told, std::vector<int>{b});
  EXPECT_FALSE(handles.is_open(b));
}

}  // namespace
}  // namespace hexapod::sim
