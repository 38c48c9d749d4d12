#pragma once
// What a session reads requests from and writes replies to: a TCP connection (a stream
// of lines) or a WebSocket (one request a message). The session (session.hpp) holds
// every rule of the protocol: access, the lock, subscriptions, back-pressure, limits;
// a transport only moves bytes, so the panel's WebSocket and the TCP port are served by
// the same code.
//
// Threading: called on the transport's executor (a strand, or the io_context's own
// executor when one thread runs it) only.
#include <boost/asio/any_io_executor.hpp>
#include <boost/asio/buffer.hpp>
#include <boost/asio/ip/address.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/system/error_code.hpp>
#include <cstddef>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace hexapod::server {

class Transport {
 public:
  using ReadHandler = std::function<void(const boost::system::error_code&, std::size_t bytes, bool message_end)>;
  using WriteHandler = std::function<void(const boost::system::error_code&, std::size_t bytes)>;
  virtual ~Transport() = default;

  virtual boost::asio::any_io_executor executor() = 0;
  // The client's address, and how the logs and `stats` name the connection
  // ("10.0.0.5:40122", "127.0.0.1:40122 (WebSocket)").
  virtual const boost::asio::ip::address& address() const = 0;
  virtual const std::string& peer() const = 0;
  // True: the transport delivers messages, each one request whole (message_end says
  // where one ends), and newlines inside one are part of it. False: a byte stream that
  // newlines split into requests.
  virtual bool framed() const = 0;
  // Reads what came, at most `into`'s size; once end of input comes, an error (eof).
  virtual void async_read_some(boost::asio::mutable_buffer into, ReadHandler handler) = 0;
  // Writes each buffer whole and in order: a line ending with '\n', which a framed
  // transport sends as one message without it. The buffers stay valid until the handler.
  virtual void async_write(const std::vector<boost::asio::const_buffer>& lines, WriteHandler handler) = 0;
  // Ends the connection: output not yet written is lost. Idempotent.
  virtual void close() = 0;
};

// A TCP connection of the JSON-lines and text-console port. `socket`'s executor must be a
// strand, or the io_context's own when one thread runs it (ServerOptions::io_threads).
std::shared_ptr<Transport> make_tcp_transport(boost::asio::ip::tcp::socket socket, int send_buffer);

}  // namespace hexapod::server
