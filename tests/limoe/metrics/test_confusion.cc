// ConfusionMatrix against counts worked out by hand.
#include <ATen/ATen.h>

#include <cmath>

#include "limoe/metrics/confusion.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

using limoe::metrics::ConfusionMatrix;

TEST_CASE("confusion matrix counts, IoU and mIoU by hand", "[metrics]") {
  // 3 classes, ignore = 3.
  //   target: 0 0 0 1 1 2 3 3
  //   pred:   0 0 1 1 2 2 0 1
  ConfusionMatrix cm(3);
  cm.update(at::tensor({0, 0, 1, 1, 2, 2, 0, 1}, at::kLong), at::tensor({0, 0, 0, 1, 1, 2, 3, 3}, at::kLong));
  CHECK(cm.total() == 6);  // the two ignored points are skipped
  CHECK(cm.count(0, 0) == 2);
  CHECK(cm.count(0, 1) == 1);
  CHECK(cm.count(1, 1) == 1);
  CHECK(cm.count(1, 2) == 1);
  CHECK(cm.count(2, 2) == 1);
  // class 0: TP 2, FP 0, FN 1 -> 2/3; class 1: TP 1, FP 1, FN 1 -> 1/3; class 2: TP 1, FP 1, FN 0 -> 1/2
  auto iou = cm.iou();
  CHECK(iou[0] == Approx(2.0 / 3.0));
  CHECK(iou[1] == Approx(1.0 / 3.0));
  CHECK(iou[2] == Approx(0.5));
  CHECK(cm.miou() == Approx((2.0 / 3.0 + 1.0 / 3.0 + 0.5) / 3.0));
  CHECK(cm.accuracy() == Approx(4.0 / 6.0));
}

TEST_CASE("absent classes are left out of the mean; merge adds counts", "[metrics]") {
  ConfusionMatrix a(4), b(4);
  a.update(at::tensor({0, 1}, at::kLong), at::tensor({0, 1}, at::kLong));
  auto iou = a.iou();
  CHECK(std::isnan(iou[2]));
  CHECK(std::isnan(iou[3]));
  CHECK(a.miou() == Approx(1.0));
  b.update(at::tensor({1}, at::kLong), at::tensor({0}, at::kLong));
  a.merge(b);
  CHECK(a.count(0, 1) == 1);
  CHECK(a.iou()[0] == Approx(0.5));   // TP 1, FN 1
  CHECK(a.iou()[1] == Approx(0.5));   // TP 1, FP 1
  ConfusionMatrix empty(2);
  CHECK(empty.miou() == 0.0);
  CHECK(empty.accuracy() == 0.0);
}

TEST_CASE("confusion matrix agrees with a per-point loop on random labels", "[metrics]") {
  const int64_t C = 6, N = 5000;
  at::Tensor target = at::randint(0, C + 1, {N}, at::kLong);  // includes ignore = C
  at::Tensor pred = at::randint(0, C, {N}, at::kLong);
  ConfusionMatrix cm(C);
  cm.update(pred, target);
  std::vector<int64_t> ref(C * C, 0);
  auto t = target.accessor<int64_t, 1>();
  auto p = pred.accessor<int64_t, 1>();
  for (int64_t i = 0; i < N; ++i)
    if (t[i] != C) ++ref[t[i] * C + p[i]];
  CHECK(cm.counts() == ref);
}

TEST_CASE("confusion matrix rejects ids out of range and mismatched sizes", "[metrics][errors]") {
  ConfusionMatrix cm(3);
  CHECK_THROWS_WITH(cm.update(at::tensor({5}, at::kLong), at::tensor({1}, at::kLong)),
                    Catch::Contains("pred") && Catch::Contains("5"));
  CHECK_THROWS_WITH(cm.update(at::tensor({1}, at::kLong), at::tensor({-1}, at::kLong)),
                    Catch::Contains("target"));
  CHECK_THROWS_WITH(cm.update(at::tensor({1, 2}, at::kLong), at::tensor({1}, at::kLong)),
                    Catch::Contains("equal N"));
  ConfusionMatrix other(4);
  CHECK_THROWS(cm.merge(other));
}

TEST_CASE("per-class accuracy and mAcc by hand", "[metrics]") {
  // 4 classes, ignore = 4.
  //   target: 0 0 0 0 1 1 2 4 4
  //   pred:   0 0 0 1 1 0 3 2 2
  // class 0: 3 of 4 right; class 1: 1 of 2; class 2: 0 of 1; class 3: no ground truth (only
  // predicted once) -> undefined accuracy although its IoU (0 / 1) is defined.
  ConfusionMatrix cm(4);
  cm.update(at::tensor({0, 0, 0, 1, 1, 0, 3, 2, 2}, at::kLong), at::tensor({0, 0, 0, 0, 1, 1, 2, 4, 4}, at::kLong));
  const auto acc = cm.class_accuracy();
  REQUIRE(acc.size() == 4);
  CHECK(acc[0] == Approx(0.75));
  CHECK(acc[1] == Approx(0.5));
  CHECK(acc[2] == 0.0);
  CHECK(std::isnan(acc[3]));
  CHECK_FALSE(std::isnan(cm.iou()[3]));
  CHECK(cm.macc() == Approx((0.75 + 0.5 + 0.0) / 3.0));
  // overall accuracy weights points, mAcc weights classes: 4 / 7 vs 5 / 12.
  CHECK(cm.accuracy() == Approx(4.0 / 7.0));
  CHECK(ConfusionMatrix(3).macc() == 0.0);
}
