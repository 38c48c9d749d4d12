// Installing hexapodd (packaging/CMakeLists.txt): `cmake --install` into a DESTDIR and
// the installed daemon run from there on its installed configuration; the systemd
// units checked by systemd-analyze; the Debian package's metadata and contents, lintian,
// and an install and purge in a throwaway root (dpkg --root).
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <nlohmann/json.hpp>
#include <array>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>

#include "process.hpp"

namespace hexapod::test {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

const std::string kBinary = HEXAPOD_BINARY_DIR;

struct Outcome {
  int status = -1;
  std::string output;  // standard output and error
};

// Runs a shell command line (bounded by `timeout`, via coreutils' timeout).
Outcome run(const std::string& command, int timeout_s = 120) {
  Outcome r;
  const std::string line = "timeout " + std::to_string(timeout_s) + " sh -c '" +
                           std::regex_replace(command, std::regex("'"), "'\\''") + "' 2>&1";
  FILE* pipe = ::popen(line.c_str(), "r");
  if (pipe == nullptr) return r;
  std::array<char, 4096> buffer{};
  for (std::size_t n; (n = std::fread(buffer.data(), 1, buffer.size(), pipe)) > 0;) r.output.append(buffer.data(), n);
  const int status = ::pclose(pipe);
  r.status = WIFEXITED(status) ? WEXITSTATUS(status) : 128;
  return r;
}

bool have(const std::string& program) { return run("command -v " + program + " >/dev/null").status == 0; }

std::string file_text(const fs::path& file) {
  std::ifstream in(file);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// `cmake --install` of this build tree into DIR/root with the package's prefix /usr.
fs::path install_into(const std::string& name) {
  const fs::path root = fs::path(scratch_dir(name)) / "root";
  const Outcome installed = run("DESTDIR=" + root.string() + " cmake --install " + kBinary + " --prefix /usr");
  EXPECT_EQ(installed.status, 0) << installed.output;
  return root;
}

const std::vector<std::string> kPrograms = {"galil-sim",   "hexapod-console", "hexapod-scan", "hexapod-kin",
                                            "hexapod-plan", "hexapod-token"};

TEST(Install, DestdirHoldsEveryFileAndTheInstalledDaemonServesItsInstalledConfiguration) {
  const fs::path root = install_into("install-destdir");
  std::vector<fs::path> expected = {"usr/sbin/hexapodd",
                                    "etc/hexapodd/hexapodd.json",
                                    "etc/hexapodd/m3.json",
                                    "etc/hexapodd/galil-m3.json",
                                    "lib/systemd/system/hexapodd.service",
                                    "lib/systemd/system/hexapodd@.service",
                                    "usr/share/man/man8/hexapodd.8.gz",
                                    "usr/share/doc/hexapodd/README.md",
                                    "usr/share/doc/hexapodd/operations.md",
                                    "usr/share/doc/hexapodd/copyright",
                                    "usr/share/doc/hexapodd/changelog.Debian.gz",
                                    "usr/lib/python3/dist-packages/hexapod_client/__init__.py",
                                    "usr/lib/python3/dist-packages/hexapod_client/client.py"};
  for (const auto& p : kPrograms) {
    expected.push_back("usr/bin/" + p);
    expected.push_back("usr/share/man/man1/" + p + ".1.gz");
  }
  for (const auto& p : expected) EXPECT_TRUE(fs::is_regular_file(root / p)) << p;
  EXPECT_TRUE(fs::is_directory(root / "var/lib/hexapodd"));
  for (const auto& p : kPrograms) EXPECT_EQ(::access((root / "usr/bin" / p).c_str(), X_OK), 0) << p;
  const Outcome man = run("zcat " + (root / "usr/share/man/man8/hexapodd.8.gz").string());
  EXPECT_NE(man.output.find(".TH HEXAPODD \"8\""), std::string::npos) << man.output.substr(0, 300);
  EXPECT_NE(man.output.find("check\\-config"), std::string::npos);

  const std::string daemon = (root / "usr/sbin/hexapodd").string();
  const std::string config = (root / "etc/hexapodd/hexapodd.json").string();
  const std::string state = (root / "var/lib/hexapodd").string();
  const Outcome checked = run(daemon + " --check-config " + config + " --state-dir " + state);
  EXPECT_EQ(checked.status, 0) << checked.output;
  EXPECT_NE(checked.output.find("OK: 1 device (sim/hexapod/m3 on sim)"), std::string::npos) << checked.output;

  // The installed daemon on the installed configuration (its m3.json found beside it in etc/).
  ChildProcess p(daemon, {"--config", config, "--port", "0", "--state-dir", state, "--time-scale", "20"},
                 (root / "../hexapodd.log").string());
  const auto port = listening_port(p, 15000ms);
  ASSERT_TRUE(port.has_value()) << file_text(root / "../hexapodd.log");
  LineClient c;
  ASSERT_TRUE(c.connect(*port));
  EXPECT_EQ(c.request("state").value_or(""), "ON");
  const auto moved = c.request(R"({"id":1,"op":"command","name":"MoveTo","arg":{"z":0.5}})");
  EXPECT_NE(moved.value_or("").find("\"ok\":true"), std::string::npos) << moved.value_or("");
  EXPECT_NE(c.request("wait", 30000ms).value_or("").find("ON move complete"), std::string::npos);
  EXPECT_TRUE(fs::exists(root / "var/lib/hexapodd/hexapodd.lock"));

  // The installed Python client, from its installed directory.
  const Outcome python = run("PYTHONPATH=" + (root / "usr/lib/python3/dist-packages").string() +
                         " /usr/bin/python3 -c 'from hexapod_client import Client; c = Client(\"127.0.0.1\", " +
                         std::to_string(*port) + "); print(c.request(\"read\", attrs=[\"z\"])[\"values\"][\"z\"][\"value\"])'");
  EXPECT_EQ(python.status, 0) << python.output;
  EXPECT_NEAR(std::atof(python.output.c_str()), 0.5, 1e-3) << python.output;

  p.signal(SIGTERM);
  EXPECT_EQ(p.wait(10000ms), 0);
}

// systemd-analyze checks a unit on the host: the command must exist where ExecStart says.
// A copy of each unit runs the DESTDIR's daemon; the template is checked as one instance.
TEST(Install, TheUnitsPassSystemdAnalyzeVerifyAndSecurity) {
  const fs::path root = install_into("install-units");
  const std::string unit = file_text(root / "lib/systemd/system/hexapodd.service");
  const std::string templ = file_text(root / "lib/systemd/system/hexapodd@.service");
  for (const char* line :
       {"Type=notify\n", "ExecStart=/usr/sbin/hexapodd --config /etc/hexapodd/hexapodd.json --state-dir ${STATE_DIRECTORY}\n",
        "ExecReload=/bin/kill -HUP $MAINPID\n", "Restart=on-failure\n", "User=hexapod\n", "StateDirectory=hexapodd\n",
        "ConfigurationDirectory=hexapodd\n", "NoNewPrivileges=yes\n", "ProtectSystem=strict\n", "ProtectHome=yes\n",
        "PrivateTmp=yes\n", "RestrictAddressFamilies=AF_INET AF_INET6 AF_UNIX\n", "CapabilityBoundingSet=\n"})
    EXPECT_NE(unit.find(line), std::string::npos) << line;
  EXPECT_NE(templ.find("ExecStart=/usr/sbin/hexapodd --config /etc/hexapodd/%i.json"), std::string::npos);
  EXPECT_NE(templ.find("StateDirectory=hexapodd/%i\n"), std::string::npos);
  if (!have("systemd-analyze")) GTEST_SKIP() << "systemd-analyze is not installed (package systemd)";

  const fs::path dir = root / "../verify";
  fs::create_directories(dir);
  const std::string daemon = (root / "usr/sbin/hexapodd").string();
  std::ofstream(dir / "hexapodd.service") << std::regex_replace(unit, std::regex("/usr/sbin/hexapodd"), daemon);
  std::ofstream(dir / "hexapodd@m3.service") << std::regex_replace(templ, std::regex("/usr/sbin/hexapodd"), daemon);
  const std::string cd = "cd " + dir.string() + " && ";
  const Outcome verified = run(cd + "systemd-analyze verify --man=no hexapodd.service hexapodd@m3.service");
  EXPECT_EQ(verified.status, 0) << verified.output;
  EXPECT_EQ(verified.output, "") << "systemd-analyze verify warns";  // it exits 0 on unknown keys: they are printed

  // The check itself catches a mistake (else the test above could not fail).
  std::ofstream(dir / "typo.service") << std::regex_replace(unit, std::regex("ProtectHome="), "ProtectHom=");
  EXPECT_NE(run(cd + "systemd-analyze verify --man=no typo.service").output.find("Unknown key"), std::string::npos);

  for (const char* name : {"hexapodd.service", "hexapodd@m3.service"}) {
    const Outcome security = run(cd + "systemd-analyze security --offline=yes " + name);
    std::smatch m;
    ASSERT_TRUE(std::regex_search(security.output, m, std::regex("Overall exposure level for [^:]+: ([0-9.]+)")))
        << security.output;
    EXPECT_LE(std::stod(m[1].str()), 1.5) << name << "\n" << security.output;
  }
}

#ifdef HEXAPOD_PACKAGE_TEST
void check_metadata(const std::string& deb) {
  EXPECT_EQ(fs::path(deb).filename().string().rfind("hexapodd_0.1.0-1_", 0), 0u) << deb;
  const Outcome info = run("dpkg-deb --info " + deb);
  ASSERT_EQ(info.status, 0) << info.output;
  for (const char* field : {"Package: hexapodd\n", "Version: 0.1.0-1\n", "Section: science\n", "Priority: optional\n"})
    EXPECT_NE(info.output.find(field), std::string::npos) << field << info.output;
  std::smatch depends;
  ASSERT_TRUE(std::regex_search(info.output, depends, std::regex("\n Depends: ([^\n]*)\n"))) << info.output;
  // dpkg-shlibdeps over the programs: libc, libstdc++, libsystemd (sd_notify), libssl (token hashes), libedit (console).
  for (const char* library : {"libc6 (>=", "libstdc++6 (>=", "libsystemd0", "libssl3", "libedit2", "passwd"})
    EXPECT_NE(depends[1].str().find(library), std::string::npos) << library << " in " << depends[1].str();
  for (const char* part : {"conffiles", "postinst", "prerm", "postrm", "md5sums"})
    EXPECT_NE(info.output.find(part), std::string::npos) << part;
  const Outcome conffiles = run("dpkg-deb --ctrl-tarfile " + deb + " | tar -xOf - ./conffiles");
  EXPECT_EQ(conffiles.output, "/etc/hexapodd/hexapodd.json\n/etc/hexapodd/m3.json\n/etc/hexapodd/galil-m3.json\n");
}

void check_contents(const std::string& deb, const std::string& dir) {
  const Outcome contents = run("dpkg-deb --contents " + deb);
  ASSERT_EQ(contents.status, 0) << contents.output;
  for (const char* path : {" ./usr/sbin/hexapodd\n", " ./usr/bin/hexapod-console\n", " ./usr/bin/galil-sim\n",
                           " ./etc/hexapodd/hexapodd.json\n", " ./lib/systemd/system/hexapodd.service\n",
                           " ./lib/systemd/system/hexapodd@.service\n", " ./var/lib/hexapodd/\n",
                           " ./usr/share/man/man8/hexapodd.8.gz\n", " ./usr/share/doc/hexapodd/copyright\n",
                           " ./usr/lib/python3/dist-packages/hexapod_client/client.py\n"})
    EXPECT_NE(contents.output.find(path), std::string::npos) << path;
  for (const char* absent : {"/usr/local", "_tests", "test-scratch", "__pycache__", "CMakeFiles"})
    EXPECT_EQ(contents.output.find(absent), std::string::npos) << absent;
  EXPECT_NE(contents.output.find("root/root"), std::string::npos);  // files owned by root in the package
  const Outcome stripped = run("dpkg-deb --fsys-tarfile " + deb + " | tar -xOf - ./usr/sbin/hexapodd > " + dir +
                           "/hexapodd && file " + dir + "/hexapodd");
  EXPECT_NE(stripped.output.find(", stripped"), std::string::npos) << stripped.output;
}

void check_lintian(const std::string& deb) {
  if (!have("lintian")) {
    std::printf("lintian is not installed: not run\n");
    return;
  }
  const Outcome lint = run("lintian --no-cfg --allow-root " + deb, 300);
  std::istringstream lines(lint.output);
  for (std::string line; std::getline(lines, line);) EXPECT_NE(line.rfind("E: ", 0), 0u) << line;
  std::printf("lintian:\n%s", lint.output.c_str());
}

// dpkg into a throwaway root: the maintainer scripts run outside a chroot
// (--force-script-chrootless) with DPKG_ROOT set, which they honour (useradd --prefix).
// The root has no libc, so dependencies are not checked (--force-depends).
void check_install_and_purge(const std::string& deb, const std::string& dir) {
  if (::geteuid() != 0) {
    std::printf("not root: dpkg --root not tried (the package's files are owned by root)\n");
    return;
  }
  const fs::path root = fs::path(dir) / "root";
  fs::create_directories(root / "var/lib/dpkg/info");
  fs::create_directories(root / "var/lib/dpkg/updates");
  fs::create_directories(root / "etc");
  std::ofstream(root / "var/lib/dpkg/status").close();
  std::ofstream(root / "etc/passwd") << "root:x:0:0:root:/root:/bin/sh\n";
  std::ofstream(root / "etc/group") << "root:x:0:\n";
  std::ofstream(root / "etc/shadow") << "root:*:19000:0:99999:7:::\n";
  std::ofstream(root / "etc/gshadow") << "root:*::\n";
  const std::string dpkg = "dpkg --root=" + root.string() + " --force-script-chrootless --force-depends --log=/dev/null ";
  const Outcome installed = run(dpkg + "--install " + deb);
  ASSERT_EQ(installed.status, 0) << installed.output;
  EXPECT_NE(run(dpkg + "--status hexapodd").output.find("Status: install ok installed"), std::string::npos);
  EXPECT_TRUE(fs::is_regular_file(root / "usr/sbin/hexapodd"));
  EXPECT_TRUE(fs::is_regular_file(root / "lib/systemd/system/hexapodd.service"));
  const std::string passwd = file_text(root / "etc/passwd");
  std::smatch user;
  ASSERT_TRUE(std::regex_search(passwd, user, std::regex("\nhexapod:x:([0-9]+):([0-9]+):[^:]*:/var/lib/hexapodd:/usr/sbin/nologin\n")))
      << passwd;
  EXPECT_LT(std::stoi(user[1].str()), 1000);  // a system user
  struct stat state {};
  ASSERT_EQ(::stat((root / "var/lib/hexapodd").c_str(), &state), 0);
  EXPECT_EQ(state.st_uid, static_cast<uid_t>(std::stoi(user[1].str())));
  EXPECT_EQ(state.st_mode & 0777, 0750u);
  // Reinstalling (an upgrade's configure) keeps the one user.
  ASSERT_EQ(run(dpkg + "--install " + deb).status, 0);
  const std::string again = file_text(root / "etc/passwd");
  EXPECT_EQ(again.find("hexapod:"), again.rfind("hexapod:")) << again;

  // What a running service leaves: a tokens file, properties, a lock.
  std::ofstream(root / "etc/hexapodd/tokens") << "alice operator " << std::string(64, 'a') << "\n";
  std::ofstream(root / "var/lib/hexapodd/sim_hexapod_m3.properties.json") << "{}";
  std::ofstream(root / "var/lib/hexapodd/hexapodd.lock") << "1234\n";
  const Outcome removed = run(dpkg + "--remove hexapodd");
  ASSERT_EQ(removed.status, 0) << removed.output;
  EXPECT_TRUE(fs::exists(root / "etc/hexapodd/hexapodd.json"));  // remove keeps the configuration
  EXPECT_FALSE(fs::exists(root / "usr/sbin/hexapodd"));
  const Outcome purged = run(dpkg + "--purge hexapodd");
  ASSERT_EQ(purged.status, 0) << purged.output;

  // Nothing left but the dpkg database and the account files we made, without hexapod.
  const std::set<std::string> ours = {"etc", "etc/passwd", "etc/group", "etc/shadow", "etc/gshadow", "var", "var/lib"};
  std::vector<std::string> left;
  for (const auto& entry : fs::recursive_directory_iterator(root)) {
    const std::string rel = fs::relative(entry.path(), root).string();
    if (rel.rfind("var/lib/dpkg", 0) == 0 || ours.contains(rel)) continue;
    if (rel.size() > 1 && rel.back() == '-' && ours.contains(rel.substr(0, rel.size() - 1))) continue;  // useradd's backups
    left.push_back(rel);
  }
  EXPECT_TRUE(left.empty()) << "left after purge: " << ::testing::PrintToString(left);
  for (const char* file : {"etc/passwd", "etc/group", "etc/shadow", "etc/gshadow"})
    EXPECT_EQ(file_text(root / file).find("hexapod"), std::string::npos) << file << ": " << file_text(root / file);
  EXPECT_EQ(run(dpkg + "--status hexapodd").output.find("install ok installed"), std::string::npos);
}
// The .deb, built by CPack from this tree as `make package` builds it. CPack first runs
// the preinstall target (the whole build), which finds everything up to date when ctest
// runs after the build. One test, so that the package is built once.
TEST(Package, BuildsWithItsMetadataAndContentsPassesLintianAndInstallsAndPurgesInAThrowawayRoot) {
  const std::string dir = scratch_dir("install-package");
  const Outcome made =
      run("cpack --config " + kBinary + "/CPackConfig.cmake -B " + dir + "/cpack -D CPACK_OUTPUT_FILE_PREFIX=" + dir, 600);
  std::string deb;
  for (const auto& entry : fs::directory_iterator(dir))
    if (entry.path().extension() == ".deb") deb = entry.path().string();
  ASSERT_FALSE(deb.empty()) << "cpack made no .deb:\n" << made.output;
  {
    SCOPED_TRACE("metadata");
    check_metadata(deb);
  }
  {
    SCOPED_TRACE("contents");
    check_contents(deb, dir);
  }
  {
    SCOPED_TRACE("lintian");
    check_lintian(deb);
  }
  {
    SCOPED_TRACE("dpkg --root");
    check_install_and_purge(deb, dir);
  }
}
#endif

}  // namespace
}  // namespace hexapod::test
