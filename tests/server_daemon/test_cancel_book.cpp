// CancelBook: which planning requests a cancel reaches, and what it does to them.

#include <gtest/gtest.h>

#include "cancel_book.hpp"

using occ4d::server::CancelBook;
using occ4d::server::CancelOutcome;

TEST(CancelBook, QueuedRequestIsDroppedRunningOneIsStopped) {
  CancelBook book;
  auto queued = book.track("alice", 1);
  auto running = book.track("alice", 2);
  ASSERT_TRUE(running->start());
  EXPECT_EQ(book.cancel("alice", 1), CancelOutcome::kDropped);
  EXPECT_EQ(book.cancel("alice", 2), CancelOutcome::kStopping);
  EXPECT_FALSE(queued->start()) << "a request cancelled in the queue must not run";
  EXPECT_TRUE(queued->cancelled());
  EXPECT_TRUE(running->cancelled());
}

TEST(CancelBook, OnlyTheSendersOwnRequestIsReached) {
  CancelBook book;
  auto request = book.track("alice", 7);
  EXPECT_EQ(book.cancel("bob", 7), CancelOutcome::kNotFound);
  EXPECT_EQ(book.cancel("alice", 8), CancelOutcome::kNotFound);
  EXPECT_FALSE(request->cancelled());
  EXPECT_TRUE(request->start());
}

TEST(CancelBook, AnsweredRequestLeavesTheBook) {
  CancelBook book;
  {
    auto request = book.track("alice", 1);
    EXPECT_EQ(book.tracked(), 1u);
    ASSERT_TRUE(request->start());
  }  // the job is done and lets go of its control
  EXPECT_EQ(book.tracked(), 0u);
  EXPECT_EQ(book.cancel("alice", 1), CancelOutcome::kNotFound);
}

// Request and cancel travel on different topics: a cancel may be taken before its request.
TEST(CancelBook, CancelThatOvertakesItsRequestStillDropsIt) {
  CancelBook book;
  EXPECT_EQ(book.cancel("alice", 3), CancelOutcome::kNotFound);
  auto late = book.track("alice", 3);
  EXPECT_TRUE(late->cancelled());
  EXPECT_FALSE(late->start());
  auto other = book.track("alice", 4);  // the early cancel was for 3 only, and is used up
  EXPECT_TRUE(other->start());
  late.reset();
  auto again = book.track("alice", 3);
  EXPECT_FALSE(again->cancelled());
}

// A cancel naming another client's request from another DDS participant is refused: a client id
// is not a credential (anyone can write it), the writing participant is known to the server.
TEST(CancelBook, CancelFromAnotherParticipantIsRefused) {
  CancelBook book;
  auto request = book.track("alice.0000000000000001", 5, /*participant=*/11);
  EXPECT_EQ(book.cancel("alice.0000000000000001", 5, /*participant=*/22), CancelOutcome::kRefused);
  EXPECT_FALSE(request->cancelled());
  EXPECT_EQ(book.cancel("alice.0000000000000001", 5, /*participant=*/11), CancelOutcome::kDropped);
  EXPECT_TRUE(request->cancelled());
  // An early cancel from a stranger does not pre-cancel the request when it arrives.
  EXPECT_EQ(book.cancel("alice.0000000000000001", 6, 22), CancelOutcome::kNotFound);
  auto late = book.track("alice.0000000000000001", 6, 11);
  EXPECT_FALSE(late->cancelled());
}
