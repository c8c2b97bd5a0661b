// Configuration: TOML file, unknown keys, module map, command line over the file.
#include <gtest/gtest.h>  // TEST, EXPECT_*

#include <cstdio>  // std::fopen
#include <string>  // std::string

#include "config.hpp"  // Config, load_config_file, parse_command_line

using namespace pinarrayd;

namespace {
std::string write(const std::string& text) {
  static int n = 0;
  const std::string p = testing::TempDir() + "pinarrayd_cfg_" + std::to_string(getpid()) + "_" +
                        std::to_string(n++) + ".toml";
  FILE* f = std::fopen(p.c_str(), "w");
  std::fputs(text.c_str(), f);
  std::fclose(f);
  return p;
}
int parse(std::vector<std::string> args, Config* c) {
  std::vector<char*> argv;
  args.insert(args.begin(), "pinarrayd");
  for (auto& a : args) argv.push_back(a.data());
  return parse_command_line(static_cast<int>(argv.size()), argv.data(), c);
}
}  // namespace

TEST(Config, ShippedDefaultFileLoads) {
  Config c;
  EXPECT_EQ(load_config_file(PINARRAYD_DEFAULT_TOML, &c), "");
  EXPECT_EQ(finish_config(&c), "");
  EXPECT_EQ(c.bus, "sim");
  EXPECT_EQ(c.layout.modules.size(), 16u);
  EXPECT_DOUBLE_EQ(c.t_msg_s, 0.005);
}

TEST(Config, FileWithModuleMap) {
  Config c;
  const std::string p = write(
      "[bus]\ntype = \"socketcan\"\ninterface = \"vcan0\"\nbitrate = 1000000\n"
      "[scheduler]\nt_msg = 0.001\nmode = \"bus-limited\"\n"
      "[array]\nrows = 1\ncols = 2\nmodules = [ {node = 7, x = 1, y = 0}, {node = 9, x = 0, y = 0} "
      "]\n"
      "[lcm]\nprefix = \"B2_\"\n");
  ASSERT_EQ(load_config_file(p, &c), "");
  ASSERT_EQ(finish_config(&c), "");
  EXPECT_EQ(c.interface, "vcan0");
  EXPECT_EQ(c.bitrate, 1000000);
  EXPECT_EQ(c.mode, "bus-limited");
  ASSERT_EQ(c.layout.modules.size(), 2u);
  EXPECT_EQ(c.layout.modules[0].node, 7);
  EXPECT_EQ(c.layout.modules[0].x, 1);
  EXPECT_TRUE(c.layout.has_node(9));
  EXPECT_EQ(c.prefix, "B2_");
}

TEST(Config, ErrorsAreClear) {
  Config c;
  EXPECT_NE(load_config_file(write("[bus]\nbitrat = 5\n"), &c).find("unknown key 'bus.bitrat'"),
            std::string::npos);
  EXPECT_NE(load_config_file(write("[bus]\nbitrate = \"fast\"\n"), &c).find("wrong type"),
            std::string::npos);
  EXPECT_NE(load_config_file(write("[bus\n"), &c).find("line 1"), std::string::npos);
  Config d;
  ASSERT_EQ(
      load_config_file(write("[array]\nrows = 2\ncols = 2\nmodules = [{node = 1, x = 0, y = 0}, "
                             "{node = 1, x = 1, y = 0}]\n"),
                       &d),
      "");
  EXPECT_NE(finish_config(&d).find("node 1 twice"), std::string::npos);
  Config e;
  e.t_msg_s = 0.5;
  EXPECT_NE(finish_config(&e).find("t_msg"), std::string::npos);
  Config f;
  f.layout = Layout::raster(16, 16);
  EXPECT_NE(finish_config(&f).find("127"), std::string::npos);
}

TEST(Config, CommandLineOverridesFile) {
  Config c;
  const std::string p = write("[scheduler]\nt_msg = 0.02\n[array]\nrows = 2\ncols = 2\n");
  ASSERT_EQ(parse({"--config", p, "--t-msg", "0.001", "--cols", "5", "--lcm-url",
                   "udpm://239.255.76.67:7000?ttl=0"},
                  &c),
            -1);
  EXPECT_DOUBLE_EQ(c.t_msg_s, 0.001);
  EXPECT_EQ(c.layout.rows, 2);
  EXPECT_EQ(c.layout.cols, 5);
  EXPECT_EQ(c.layout.modules.size(), 10u);
  EXPECT_EQ(c.bus, "sim");
  EXPECT_EQ(c.lcm_url, "udpm://239.255.76.67:7000?ttl=0");
  Config d;
  EXPECT_EQ(parse({"--bus", "socketcan"}, &d), 2);  // needs an interface
  Config e;
  EXPECT_EQ(parse({"--interface", "can0"}, &e), -1);
  EXPECT_EQ(e.bus, "socketcan");
}

TEST(Config, OneBusOfABiggerArray) {
  Config c;
  const std::string p = write(
      "[array]\nrows = 64\ncols = 64\nfirst_module = 221\nmodule_count = 110\n"
      "[lcm]\nprefix = \"PINARRAY_B2_\"\nplan_channel = \"PINARRAY_PLAN\"\n");
  ASSERT_EQ(load_config_file(p, &c), "");
  ASSERT_EQ(finish_config(&c), "");
  ASSERT_EQ(c.layout.modules.size(), 110u);
  EXPECT_EQ(c.layout.modules[0].node, 1);  // module 221 = (28, 3)
  EXPECT_EQ(c.layout.modules[0].x, 28);
  EXPECT_EQ(c.layout.modules[0].y, 3);
  EXPECT_EQ(c.layout.modules[109].node, 110);  // module 330 = (9, 5)
  EXPECT_EQ(c.layout.modules[109].x, 9);
  EXPECT_EQ(c.layout.modules[109].y, 5);
  EXPECT_EQ(c.plan_channel_name(), "PINARRAY_PLAN");
  EXPECT_EQ(c.command_channel_name(), "PINARRAY_B2_COMMAND");

  Config d;
  ASSERT_EQ(parse({"--rows", "64", "--cols", "64", "--first-module", "4071", "--module-count", "26",
                   "--plan-channel", "ALL_PLAN"},
                  &d),
            -1);
  EXPECT_EQ(d.layout.modules.size(), 26u);
  EXPECT_EQ(d.layout.modules.back().x, 63);
  EXPECT_EQ(d.layout.modules.back().y, 63);
  EXPECT_EQ(d.plan_channel_name(), "ALL_PLAN");

  Config e;
  EXPECT_NE(load_config_file(write("[array]\nrows = 4\ncols = 4\nfirst_module = 10\n"
                                   "module_count = 8\n"),
                             &e)
                .find("not inside the 4x4 array"),
            std::string::npos);
  Config f;
  EXPECT_NE(load_config_file(write("[array]\nrows = 64\ncols = 64\nfirst_module = 1\n"
                                   "module_count = 128\n"),
                             &f)
                .find("1..127"),
            std::string::npos);
  Config g;
  EXPECT_EQ(
      parse({"--rows", "64", "--cols", "64", "--first-module", "4090", "--module-count", "10"}, &g),
      2);
}

TEST(Config, StreamTimeout) {
  Config c;
  EXPECT_DOUBLE_EQ(c.stream_timeout_s, 0.5);
  ASSERT_EQ(load_config_file(write("[scheduler]\nstream_timeout = 0.25\n"), &c), "");
  EXPECT_DOUBLE_EQ(c.stream_timeout_s, 0.25);
  EXPECT_EQ(finish_config(&c), "");
  Config bad;
  bad.stream_timeout_s = 0;
  EXPECT_NE(finish_config(&bad).find("stream_timeout"), std::string::npos);
  Config cli;
  EXPECT_EQ(parse({"--stream-timeout", "2"}, &cli), -1);
  EXPECT_DOUBLE_EQ(cli.stream_timeout_s, 2.0);
}
