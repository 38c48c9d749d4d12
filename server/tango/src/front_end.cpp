// The Tango front end (hexapod/tango/front_end.hpp): Tango's start, server loop and
// shutdown around the parts that translate (docs/tango.md, "The Tango front end's
// rooms", says which file owns what).
#include "hexapod/tango/front_end.hpp"

#include <spdlog/spdlog.h>
#include <arpa/inet.h>

#include <csignal>
#include <fmt/format.h>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <tango.h>

#include "admin_commands.hpp"
#include "context.hpp"
#include "tango_class.hpp"
#include "tango_types.hpp"

namespace hexapod::tango {

void block_signals() {
  sigset_t set;
  sigemptyset(&set);
  for (int s : {SIGINT, SIGTERM, SIGHUP, SIGQUIT}) sigaddset(&set, s);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
}

struct FrontEnd::Impl {
  Impl(const Options& options, const dev::Registry& registry, server::DeviceLocks& locks,
       std::function<void()> on_shutdown)
      : context(options, registry, locks, std::move(on_shutdown)), registration(context) {}

  Context context;
  ClassRegistration registration;  // DServer::class_factory builds from `context` while this lives
  int port = 0;
};

namespace {

// Tango::Util::init's arguments. Tango::Util is cppTango's process-wide singleton, made
// once and never deleted, and it keeps argv: they live as long as the process, here.
struct UtilArguments {
  std::vector<std::string> args;
  std::vector<char*> argv;
  bool initialised = false;
};
UtilArguments& util_arguments() {
  static UtilArguments a;
  return a;
}

dev::Error tango_refused(const std::string& desc) {
  return dev::Error{dev::reason::kInternal, "Tango refused to start: " + desc};
}

// Tango::Util::init's command line: the instance (or "nodb", the -dlist and a fixed
// port without a database) and the ORB endpoint.
std::vector<std::string> util_args(const Options& options, const std::vector<std::string>& device_names) {
  std::string names;
  for (const auto& d : device_names) names += (names.empty() ? "" : ",") + d;
  std::vector<std::string> args = {"hexapodd", options.nodb() ? "nodb" : options.instance};
  if (options.nodb()) args.insert(args.end(), {"-nodb", "-dlist", names});
  args.insert(args.end(), {"-ORBendPoint", fmt::format("giop:tcp:{}:{}", options.address,
                                                       options.nodb() ? std::to_string(options.port) : "")});
  return args;
}

}  // namespace

dev::Status FrontEnd::init(const Options& options, const std::vector<std::string>& device_names) {
  UtilArguments& a = util_arguments();
  if (a.initialised) return dev::ok_status();
  in_addr probe{};
  if (inet_pton(AF_INET, options.address.c_str(), &probe) != 1)
    return dev::Error{dev::reason::kInvalidValue,
                      "tango address '" + options.address +
                          "' must be an IPv4 literal (a host name can hang omniORB's start; ZMQ binds to it)"};
  a.args = util_args(options, device_names);
  for (auto& arg : a.args) a.argv.push_back(arg.data());
  a.argv.push_back(nullptr);
  try {
    int argc = static_cast<int>(a.args.size());
    (void)Tango::Util::init(argc, a.argv.data());
  } catch (const Tango::DevFailed& e) {
    return tango_refused(all_descs(e));
  } catch (const CORBA::Exception& e) {
    return tango_refused(std::string("CORBA ") + e._name());
  }
  a.initialised = true;
  return dev::ok_status();
}

dev::Result<std::unique_ptr<FrontEnd>> FrontEnd::start(const Options& options, const dev::Registry& registry,
                                                       server::DeviceLocks& locks, std::function<void()> on_shutdown) {
  std::unique_ptr<FrontEnd> front(new FrontEnd());
  front->impl_ = std::make_unique<Impl>(options, registry, locks, std::move(on_shutdown));
  Impl& s = *front->impl_;
  if (!s.registration.registered()) return dev::Error{dev::reason::kNotAllowed, "one Tango front end per process"};
  if (!util_arguments().initialised) {
    std::vector<std::string> names;
    for (const auto& d : registry.devices()) names.push_back(d->name());
    if (auto initialised = init(options, names); !initialised) return initialised.error();
  }
  s.port = options.nodb() ? options.port : 0;
  try {
    Tango::Util::instance()->server_init(false);  // DServer::class_factory: the class, the devices
  } catch (const Tango::DevFailed& e) {
    return tango_refused(all_descs(e));
  } catch (const CORBA::Exception& e) {
    return tango_refused(std::string("CORBA ") + e._name());
  }
  for (const auto& d : registry.devices()) d->add_update_observer([events = &s.context.events] { events->notify(); });
  wrap_admin_commands(s.context);
  s.context.events.start();
  return front;
}

FrontEnd::~FrontEnd() {
  if (!impl_) return;
  impl_->context.events.stop();
}

void FrontEnd::run() {
  sigset_t hangup;
  sigemptyset(&hangup);
  sigaddset(&hangup, SIGHUP);
  pthread_sigmask(SIG_UNBLOCK, &hangup, nullptr);
  try {
    Tango::Util::instance()->server_run();
  } catch (const Tango::DevFailed& e) {
    spdlog::error("tango: server loop ended: {}", first_desc(e));
  } catch (const CORBA::Exception& e) {
    spdlog::error("tango: server loop ended: CORBA {}", e._name());
  }
  impl_->context.shut_down();
}

std::string FrontEnd::url(const std::string& device) const {
  const Options& options = impl_->context.options;
  if (options.nodb()) return fmt::format("tango://{}:{}/{}#dbase=no", options.address, impl_->port, device);
  return device;
}

}  // namespace hexapod::tango
