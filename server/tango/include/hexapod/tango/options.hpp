#pragma once
// Where and how hexapodd serves its devices over Tango (docs/tango.md): off unless a
// port (no database) or an instance name (registered in the database of TANGO_HOST)
// is given, on the command line (--tango-port, --tango) or in the configuration's
// server.tango section.
#include <string>

namespace hexapod::tango {

struct Options {
  int port = 0;                    // > 0 and no instance: serve without a database (-nodb) on this port
  std::string instance;            // not empty: device server hexapodd/INSTANCE in the Tango database
  std::string address = "127.0.0.1";  // an IP literal: the ORB endpoint and the ZMQ event sockets bind here
  std::string class_name = "Hexapod";  // the Tango device class
  double event_period_s = 0;           // least period of one attribute's change events (0: every estimate)
  double slow_event_period_s = 0.1;    // least period of change events of attributes without abs_change
  bool enabled() const { return port > 0 || !instance.empty(); }
  bool nodb() const { return instance.empty(); }
};

}  // namespace hexapod::tango
