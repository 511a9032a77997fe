// CSV series after a crash (issue 14): a restart keeps the header and the complete rows up to
// the checkpoint's step; rows after it, a torn last row, a row with the wrong column count and
// a lost header are mended, and the file continues cleanly.
#include "px/io/series.hpp"

#include <filesystem>
#include <fstream>
#include <gtest/gtest.h>
#include <mpi.h>
#include <sstream>

using px::io::truncate_series;

TEST(Series, TruncateKeepsCompleteRowsUpToTheStep) {
  const std::string h = "step,time,a";
  int dropped = 0;
  // rows after the step go; a torn last row (no newline) goes
  EXPECT_EQ(truncate_series(h + "\n0,0,1\n10,0.1,2\n20,0.2,3\n30,0.3", h, 20, dropped),
            h + "\n0,0,1\n10,0.1,2\n20,0.2,3\n");
  EXPECT_EQ(dropped, 1);
  EXPECT_EQ(truncate_series(h + "\n0,0,1\n10,0.1,2\n20,0.2,3\n", h, 10, dropped),
            h + "\n0,0,1\n10,0.1,2\n");
  EXPECT_EQ(dropped, 1);
  // a torn row that still ends in a newline (a crash between two writes): wrong column count
  EXPECT_EQ(truncate_series(h + "\n0,0,1\n10,0.\n20,0.2,3\n", h, 20, dropped),
            h + "\n0,0,1\n20,0.2,3\n");
  EXPECT_EQ(dropped, 1);
  // the header was lost (killed before its first flush): written again, rows kept
  EXPECT_EQ(truncate_series("0,0,1\n10,0.1,2\n", h, 20, dropped), h + "\n0,0,1\n10,0.1,2\n");
  EXPECT_EQ(truncate_series("", h, 20, dropped), h + "\n");
  // rows of one step repeat (profiles: one per layer); a step that goes back is a stray row
  EXPECT_EQ(truncate_series(h + "\n10,0,1\n10,0,2\n5,0,9\n20,0,3\n", h, 20, dropped),
            h + "\n10,0,1\n10,0,2\n20,0,3\n");
  EXPECT_EQ(dropped, 1);
  // a non-numeric step field (garbage) goes
  EXPECT_EQ(truncate_series(h + "\nx1,0,1\n10,0,2\n", h, 20, dropped), h + "\n10,0,2\n");
}

TEST(Series, RestartContinuesTheFile) {
  const std::string path = ::testing::TempDir() + "px-series.csv";
  {
    std::ofstream(path) << "step,v\n0,1\n5,2\n10,3\n15,4"; // killed mid-row after step 10
  }
  {
    px::io::Series s(MPI_COMM_SELF, path, 10, "step,v");
    EXPECT_TRUE(s.resumed());
    s.row("{},{}", 15, 5);
    s.flush();
  }
  std::ifstream in(path);
  std::stringstream got;
  got << in.rdbuf();
  EXPECT_EQ(got.str(), "step,v\n0,1\n5,2\n10,3\n15,5\n");
  {
    px::io::Series s(MPI_COMM_SELF, path, 0, "step,v"); // a fresh run starts afresh
    EXPECT_FALSE(s.resumed());
  }
  std::filesystem::remove(path);
}

TEST(Series, UnwritableFileIsAnOutputError) {
  EXPECT_THROW(px::io::Series(MPI_COMM_SELF, "/proc/px-no-such/diagnostics.csv", 0, "step"),
               std::runtime_error);
}
