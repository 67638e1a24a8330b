// all_finite (rectify_internal.h), the finiteness check of every input, the
// Jacobian, dq and every output of a step: it must see a non-finite value at
// any position of any length (a guard for any faster form of the sum, which
// must not skip, say, an odd element left after pairs), and nothing beyond n.
#include "rectify_test_support.h"

#include <limits>

namespace
{

constexpr double kBad[] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                           -std::numeric_limits<double>::infinity()};

} // namespace

TEST(AllFinite, SeesANonFiniteValueAtEveryPositionOfEveryLength)
{
    for (int n = 1; n <= RECTIFY_TASK_DIM * RECTIFY_MAX_JOINTS; ++n) {
        std::vector<double> v(static_cast<size_t>(n), 0.25);
        for (int p = 0; p < n; ++p) {
            for (double bad : kBad) {
                v[static_cast<size_t>(p)] = bad;
                EXPECT_FALSE(all_finite(v.data(), n)) << "n " << n << ", position " << p << ", value " << bad;
                v[static_cast<size_t>(p)] = 0.25;
            }
        }
        // Beyond n is not looked at.
        std::vector<double> w(v);
        w.push_back(kBad[0]);
        EXPECT_TRUE(all_finite(w.data(), n)) << "n " << n;
    }
}

TEST(AllFinite, FiniteExtremesAreFinite)
{
    const double ok[] = {0.0,
                         -0.0,
                         std::numeric_limits<double>::max(),
                         -std::numeric_limits<double>::max(),
                         std::numeric_limits<double>::denorm_min(),
                         -std::numeric_limits<double>::min(),
                         1e300,
                         -1.0};
    const int n = static_cast<int>(sizeof ok / sizeof ok[0]);
    for (int k = 0; k <= n; ++k) {
        EXPECT_TRUE(all_finite(ok, k)) << "first " << k;
    }
    EXPECT_TRUE(all_finite(nullptr, 0));
}
