#include "usvdmpc/net/topology.h"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>
#include <vector>

namespace usvdmpc {
namespace {

using Ids = std::vector<int>;

// Plain gtest (no gmock in the link): substring check with a readable failure.
::testing::AssertionResult HasSubstr(const std::string& text, const std::string& part) {
  if (text.find(part) != std::string::npos) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "\"" << text << "\" does not contain \"" << part << "\"";
}

TEST(BuildTopologyTest, PaperTopologyIsZeroBased) {
  const Topology t = BuildTopology(TopologyConfig{}, 6);
  EXPECT_EQ(t.num_vessels, 6);
  EXPECT_EQ(t.senders[0], Ids{});
  EXPECT_EQ(t.senders[1], (Ids{0}));
  EXPECT_EQ(t.senders[3], (Ids{1}));
  EXPECT_EQ(t.senders[4], (Ids{1, 2}));
  EXPECT_EQ(t.senders[5], (Ids{2}));
  EXPECT_EQ(t.backups[3], (Ids{4}));
  EXPECT_EQ(t.backups[5], (Ids{4}));
  EXPECT_EQ(t.backups[1], Ids{});
  // Vessel 5 sends only on its backup links 5->4 and 5->6.
  EXPECT_EQ(t.receivers[4], (Ids{3, 5}));
  EXPECT_EQ(t.receivers[0], (Ids{1, 2}));
  EXPECT_EQ(t.receivers[5], Ids{});
}

TEST(BuildTopologyTest, SendersKeepFileOrderAndReceiversAreSortedUnique) {
  TopologyConfig config;
  config.edges = {{3, 4}, {1, 4}, {1, 2}, {1, 3}};
  config.backups = {{4, {2, 3}}};
  const Topology t = BuildTopology(config, 4);
  EXPECT_EQ(t.senders[3], (Ids{2, 0}));
  EXPECT_EQ(t.backups[3], (Ids{1, 2}));
  EXPECT_EQ(t.receivers[0], (Ids{1, 2, 3}));
  // 3->4 is both active and (listed as) backup-capable: one receiver entry.
  EXPECT_EQ(t.receivers[2], (Ids{3}));
}

TEST(BuildTopologyTest, RejectsIdsOutsideTheFormation) {
  TopologyConfig config;
  config.edges = {{1, 7}};
  config.backups = {};
  EXPECT_THROW(BuildTopology(config, 6), std::invalid_argument);
}

TEST(TopologyTest, HasLinkCoversActiveAndBackupLinks) {
  const Topology t = BuildTopology(TopologyConfig{}, 6);
  EXPECT_TRUE(t.HasLink(1, 3));   // 2->4 active
  EXPECT_TRUE(t.HasLink(4, 3));   // 5->4 backup
  EXPECT_TRUE(t.HasLink(4, 5));   // 5->6 backup
  EXPECT_FALSE(t.HasLink(3, 1));  // 4->2: wrong direction
  EXPECT_FALSE(t.HasLink(0, 5));  // 1->6 absent
  EXPECT_FALSE(t.HasLink(-1, 0));
  EXPECT_FALSE(t.HasLink(0, 6));
}

TEST(FindCutOffVesselTest, PaperTopologyIsConnectedWithEveryBackup) {
  EXPECT_EQ(FindCutOffVessel(BuildTopology(TopologyConfig{}, 6)), "");
}

TEST(FindCutOffVesselTest, NamesAVesselCutOffInTheNormalGraph) {
  TopologyConfig config;
  config.edges = {{1, 2}, {1, 3}, {2, 4}, {2, 5}, {3, 5}};
  config.backups = {{4, {5}}};
  const std::string why = FindCutOffVessel(BuildTopology(config, 6));
  EXPECT_TRUE(HasSubstr(why, "vessel 6"));
  EXPECT_TRUE(HasSubstr(why, "normal"));
}

TEST(FindCutOffVesselTest, NamesABackupThatCutsAVesselOff) {
  // With 3->2 applied, 2 listens only to 3, which listens only to 2.
  TopologyConfig config;
  config.edges = {{1, 2}, {2, 3}};
  config.backups = {{2, {3}}};
  const std::string why = FindCutOffVessel(BuildTopology(config, 3));
  EXPECT_TRUE(HasSubstr(why, "vessel 2"));
  EXPECT_TRUE(HasSubstr(why, "backup 3->2"));
}

TEST(FindCutOffVesselTest, ChecksLaterBackupsToo) {
  // The first backup 1->4 is fine; the second, 3->4, leaves 3 and 4 hearing
  // only each other (3 listens to 4).
  TopologyConfig config;
  config.edges = {{1, 2}, {2, 4}, {4, 3}};
  config.backups = {{4, {1, 3}}};
  const std::string why = FindCutOffVessel(BuildTopology(config, 4));
  EXPECT_TRUE(HasSubstr(why, "vessel 3"));
  EXPECT_TRUE(HasSubstr(why, "backup 3->4"));
}

TEST(FindCutOffVesselTest, ChecksAllFirstBackupsTogether) {
  // Each backup alone keeps everyone connected, but together 2 and 3 only
  // listen to each other.
  TopologyConfig config;
  config.edges = {{1, 2}, {1, 3}};
  config.backups = {{2, {3}}, {3, {2}}};
  const Topology t = BuildTopology(config, 3);
  const std::string why = FindCutOffVessel(t);
  EXPECT_TRUE(HasSubstr(why, "vessel 2"));
  EXPECT_TRUE(HasSubstr(why, "together"));
  EXPECT_TRUE(HasSubstr(why, "3->2"));
  EXPECT_TRUE(HasSubstr(why, "2->3"));
}

TEST(FindCutOffVesselTest, SingleVesselNeedsNoLinks) {
  TopologyConfig config;
  config.edges = {};
  config.backups = {};
  EXPECT_EQ(FindCutOffVessel(BuildTopology(config, 1)), "");
}

}  // namespace
}  // namespace usvdmpc
