"""Statistics over replicas, shared by the analysis scripts of the campaign's folders.

Each script imports it from the folder above its own:

    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    from replica_stats import mean_se

The standard error is the sample standard deviation (n − 1 in the denominator) over √n, the
same estimate `crater` prints for a replica set (docs/campaign.md)."""
import math

NAN = float("nan")


def mean_se_sd(x):
    """Mean, standard error of the mean and sample standard deviation of the values x.

    The mean is nan for no values; the standard error and deviation are nan for fewer than two."""
    n = len(x)
    if n == 0:
        return NAN, NAN, NAN
    m = sum(x) / n
    if n < 2:
        return m, NAN, NAN
    sd = math.sqrt(sum((v - m) ** 2 for v in x) / (n - 1))
    return m, sd / math.sqrt(n), sd


def mean_se(x):
    """Mean and standard error of the mean of the values x (see `mean_se_sd`)."""
    m, se, _ = mean_se_sd(x)
    return m, se
