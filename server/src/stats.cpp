#include "hexapod/server/stats.hpp"

namespace hexapod::server {

protocol::OrderedJson SessionStats::to_json() const {
  return protocol::OrderedJson{{"id", id},
                               {"peer", peer},
                               {"role", role},
                               {"user", user},
                               {"connected_for", connected_for},
                               {"requests", requests},
                               {"errors", errors},
                               {"events_sent", events_sent},
                               {"events_dropped", events_dropped},
                               {"lines_too_long", lines_too_long},
                               {"bytes_in", bytes_in},
                               {"bytes_out", bytes_out},
                               {"subscriptions", subscriptions},
                               {"queued", queued}};
}

protocol::OrderedJson ServerStats::to_json() const {
  protocol::OrderedJson out{{"sessions_accepted", sessions_accepted},
                            {"sessions_refused", sessions_refused},
                            {"sessions_active", sessions_active},
                            {"idle_closed", idle_closed},
                            {"requests", requests},
                            {"errors", errors},
                            {"events_sent", events_sent},
                            {"events_dropped", events_dropped},
                            {"lines_too_long", lines_too_long},
                            {"subscriptions", subscriptions},
                            {"periodic_ticks_skipped", periodic_ticks_skipped},
                            {"sessions_reserved", sessions_reserved},
                            {"waits", waits}};
  protocol::OrderedJson list = protocol::OrderedJson::array();
  for (const auto& session : sessions) list.push_back(session.to_json());
  out["sessions"] = std::move(list);
  return out;
}

}  // namespace hexapod::server
