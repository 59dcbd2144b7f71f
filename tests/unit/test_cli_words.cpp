// services/common/cli.cpp's reading of argv before CLI11 parses it: the subcommand as typed
// (cstrctl names a mistyped one) and options moved next to their subcommand (cstr-historian).
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "cstr/tooling/cli.hpp"

namespace {

struct Tool {
  CLI::App app{"tool", "tool"};
  std::string loop, db;
  bool json = false, all = false;
  Tool() {
    app.add_option("--loop", loop);
    app.add_flag("--json", json);
    auto* verify = app.add_subcommand("verify");
    verify->add_option("--db", db);
    verify->add_flag("--all-segments", all);
    app.add_subcommand("status");
  }
  std::string word(std::vector<const char*> args) {
    args.insert(args.begin(), "tool");
    return cstr::tooling::firstWord(app, static_cast<int>(args.size()), args.data());
  }
};

}  // namespace

TEST(CliWords, FirstWordSkipsOptionsAndTheirValues) {
  Tool t;
  EXPECT_EQ(t.word({"stauts"}), "stauts");
  EXPECT_EQ(t.word({"--loop", "R1", "stauts"}), "stauts");
  EXPECT_EQ(t.word({"--loop=R1", "stauts"}), "stauts");
  EXPECT_EQ(t.word({"--db", "x.db", "verify"}), "verify");  // a subcommand's option
  EXPECT_EQ(t.word({"--loop", "R1"}), "");
}

TEST(CliWords, AFlagTakesNoValue) {
  // A flag is CLI11's expected(0), with type_size 1: --json R1 used to read R1 as --json's value.
  Tool t;
  EXPECT_EQ(t.word({"--json", "--loop", "R1", "frobnicate"}), "frobnicate");
  EXPECT_EQ(t.word({"--json", "frobnicate"}), "frobnicate");
  EXPECT_EQ(t.word({"--all-segments", "verify"}), "verify");
}

TEST(CliWords, AFlagBeforeItsSubcommandMovesAfterIt) {
  Tool t;
  const char* argv[] = {"tool", "--all-segments", "verify", "--db", "x.db"};
  EXPECT_EQ(cstr::tooling::subcommandOptionsAnywhere(t.app, 5, argv),
            (std::vector<std::string>{"tool", "verify", "--all-segments", "--db", "x.db"}));
}
