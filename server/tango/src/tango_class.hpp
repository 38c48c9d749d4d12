#pragma once
// The one Tango device class of hexapodd (Options::class_name, "Hexapod"): its commands
// generated from the first device's CommandInfos, one device per name Tango gives it
// (the -dlist, or the database's registration) that the registry has.
//
// cppTango builds a server's classes in Tango::DServer::class_factory(), a member
// function with no argument that every server defines once, called by server_init and
// again by the admin device's RestartServer. The front end it is to build from can only
// reach it through the process: ClassRegistration is that one point, held by the
// FrontEnd for its lifetime (tango_class.cpp), and nothing else is process-wide.
#include <string>

#include <tango.h>

#include "context.hpp"

namespace hexapod::tango {

class HexapodTangoClass : public Tango::DeviceClass {
 public:
  HexapodTangoClass(std::string& name, Context& context);

  void command_factory() override;
  void device_factory(const Tango::DevVarStringArray* names) override;

 private:
  Context& context_;
};

// `context` is what DServer::class_factory builds the class from, while this lives.
// One per process: registered() is false when another front end holds the point.
class ClassRegistration {
 public:
  explicit ClassRegistration(Context& context);
  ~ClassRegistration();
  ClassRegistration(const ClassRegistration&) = delete;
  ClassRegistration& operator=(const ClassRegistration&) = delete;
  bool registered() const { return registered_; }

 private:
  bool registered_ = false;
};

}  // namespace hexapod::tango
