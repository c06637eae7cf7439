r"""Populations: the paper's dimer classes A-D, and polydisperse disks.

Two kinds of population live here:

* :func:`dimer_population`: the four classes A-D of Gallas & Sokolowski (1993), below;
* :func:`disk_population`: ``n`` disks whose diameters are drawn from a
  :class:`DiameterDistribution` (:class:`BidisperseDiameters`, :class:`UniformDiameters`,
  :class:`LogNormalDiameters`), the mixtures of the jamming and rheology literature
  (O'Hern et al. 2003 use 1 : 1.4, 50 : 50). See "Polydisperse disks" at the end.

Dimers: the four classes A-D
----------------------------
The paper classifies granular media made of dimers (two disks of diameters
:math:`\sigma_1, \sigma_2` with centres :math:`e` apart, Fig. 1c) into four
classes; :func:`dimer_population` builds a list of ``n`` grains of one class:

=====  =====================================  ==========================
class  diameters :math:`\sigma_1, \sigma_2`     elongation :math:`e`
=====  =====================================  ==========================
A      equal, constant                         constant
B      different, both constant                constant
C      random (independent draws)              constant
D      random                                  random
=====  =====================================  ==========================

The paper writes "e varying" for classes A and B: :math:`e` is the parameter it
varies *from one simulation to the next* (its Fig. 5). Within one population
:math:`e` is a single constant, which is what A and B build here; vary
``elongation`` between calls to scan it.

Distributions (our choice; the paper specifies none)
----------------------------------------------------
A distribution is a callable ``(rng, size) -> array`` of ``size`` positive
values drawn with the given :class:`numpy.random.Generator`. The defaults are

* diameters (classes C, D): uniform on :math:`[0.8, 1.2] \times` ``diameter``, i.e.
  a polydispersity of :math:`\pm 20\%`, each :math:`\sigma_1` and
  :math:`\sigma_2` drawn independently;
* elongation (class D): uniform on :math:`[0, 2e]` with :math:`e` = ``elongation``
  (mean :math:`e`), or on :math:`[0, 1] \times` ``diameter`` if ``elongation`` is 0.

The draws are made in a fixed order (first all ``2 n`` diameters, as an ``(n, 2)``
array filled row by row, then the ``n`` elongations), so a seed reproduces a population.

Randomness
----------
Classes C and D need an explicit ``rng``: a :class:`numpy.random.Generator` or an
int seed (converted with :func:`numpy.random.default_rng`). The global NumPy
random state is never used or changed.

Identical shapes are built once and shared: 10 000 class-A grains are the same
immutable :class:`~granular.grains.shapes.Dimer` object 10 000 times.

Example
-------
>>> from granular.grains import dimer_population
>>> grains = dimer_population(10_000, "A", elongation=0.5, mass=1.0)
>>> len(grains), len({id(g) for g in grains}), grains[0]
(10000, 1, Dimer(elongation=0.5, diameter=1.0, diameter2=1.0, mass=1.0))
>>> mixed = dimer_population(3, "D", elongation=0.5, rng=42)
>>> [round(g.elongation, 3) for g in mixed] == [round(g.elongation, 3) for g in
...                                             dimer_population(3, "D", elongation=0.5, rng=42)]
True

Polydisperse disks
------------------
A :class:`DiameterDistribution` is a distribution of the diameter :math:`d` with its moments
:math:`\langle d^k\rangle` in closed form (:meth:`~DiameterDistribution.moment`), so that the
mean :math:`\langle d\rangle`, the variance :math:`\langle d^2\rangle - \langle d\rangle^2` and the
mean disk area :math:`\pi\langle d^2\rangle/4` (what a packing fraction needs) are exact. It is
also a callable ``(rng, size) -> array``, so it serves as the ``diameter_distribution`` of
:func:`dimer_population` (classes C and D) as well. :func:`disk_population` builds the disks with
one areal density :math:`\rho`: a disk of diameter :math:`d` has mass :math:`m = \rho\pi d^2/4`
and moment of inertia :math:`I = m d^2/8 = \rho\pi d^4/32`, so the mass scales as :math:`d^2` and
the inertia as :math:`d^4`. Disks of the same diameter share one template (a bidisperse population
of 10 000 disks has two).

The time step follows the smallest grain: the stiffest contact of a linear spring :math:`k` is the
one of the lightest pair, :math:`\omega_0^2 = k(1/m_i + 1/m_j)`, largest for two of the smallest
disks, so :meth:`~granular.Simulation.recommended_dt` of a mixture is the one of its small disks
alone (:mod:`granular.timestep`).

>>> from granular.grains import BidisperseDiameters, disk_population
>>> mix = BidisperseDiameters(diameter=1.0, size_ratio=1.4, fraction=0.5)
>>> mix.mean, round(mix.variance, 6)                 # (1 + 1.4) / 2 and f (1 - f) (0.4)^2
(1.2, 0.04)
>>> disks = disk_population(1000, mix, rng=3)
>>> sorted({g.diameter for g in disks}), sum(g.diameter == 1.0 for g in disks)
([1.0, 1.4], 500)
"""

from __future__ import annotations

import math
from numbers import Integral

import numpy as np

from granular.errors import GranularError, check_array, check_nonnegative, check_positive
from granular.grains.shapes import Dimer, Disk, check_elongation

__all__ = ["GRAIN_CLASSES", "dimer_population", "as_generator", "DiameterDistribution", "BidisperseDiameters",
           "UniformDiameters", "LogNormalDiameters", "disk_population"]

#: The four classes of Gallas & Sokolowski (1993), as implemented by :func:`dimer_population`.
GRAIN_CLASSES = {
    "A": "sigma1 = sigma2 = diameter (constant); e = elongation (constant within a population)",
    "B": "sigma1 = diameter != sigma2 = diameter2 (both constant); e = elongation (constant)",
    "C": "sigma1, sigma2 drawn independently from diameter_distribution "
         "(default uniform on [0.8, 1.2] * diameter); e = elongation (constant)",
    "D": "sigma1, sigma2 drawn from diameter_distribution and e from elongation_distribution "
         "(default uniform on [0, 2 * elongation], or [0, 1] * diameter if elongation is 0)",
}

_OWNER = "dimer_population"
#: the largest population :func:`dimer_population` builds (far beyond what the engine simulates)
MAX_POPULATION = 10_000_000
#: the keywords forwarded to every Dimer
_GRAIN_KEYWORDS = frozenset({"density", "mass", "mass_model", "material"})


def as_generator(rng, owner: str = _OWNER) -> np.random.Generator:
    """Return ``rng`` as a :class:`numpy.random.Generator` (an int is a seed); refuse anything else.

    Example
    -------
    >>> import numpy as np
    >>> from granular.grains.populations import as_generator
    >>> isinstance(as_generator(7), np.random.Generator)
    True
    >>> as_generator(np.random.RandomState(0))
    Traceback (most recent call last):
    ...
    granular.errors.GranularError: dimer_population: rng must be a numpy.random.Generator or an int seed, ...
    """
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, Integral) and not isinstance(rng, bool):
        if rng < 0:
            raise GranularError(f"{owner}: rng seed must be >= 0, got {rng!r}; pass a non-negative int seed")
        return np.random.default_rng(int(rng))
    hint = (" (numpy.random.RandomState and the np.random.* functions use legacy global-style state)"
            if isinstance(rng, np.random.RandomState) else "")
    raise GranularError(f"{owner}: rng must be a numpy.random.Generator or an int seed, got {rng!r}{hint}; "
                        "pass rng=np.random.default_rng(seed) or rng=seed")


def _draw(name: str, distribution, rng, size: int) -> np.ndarray:
    if not callable(distribution):
        raise GranularError(f"{_OWNER}: {name} must be a callable (rng, size) -> array, got {distribution!r}; "
                            "pass e.g. lambda rng, size: rng.uniform(0.9, 1.1, size)")
    values = distribution(rng, size)
    return check_array(_OWNER, f"values returned by {name}", values, (size,),
                       positive=(name == "diameter_distribution"),
                       nonnegative=(name == "elongation_distribution"),
                       fix=f"{name}(rng, size) must return `size` finite values "
                           + ("> 0" if name == "diameter_distribution" else ">= 0"))


def dimer_population(n, grain_class="A", *, diameter=1.0, diameter2=None, elongation=0.0,
                     diameter_distribution=None, elongation_distribution=None, rng=None,
                     **grain_kwargs) -> list[Dimer]:
    r"""Build ``n`` dimers of the paper's class A, B, C or D.

    Parameters
    ----------
    n : int
        Number of grains, >= 0.
    grain_class : {"A", "B", "C", "D"}, default "A"
        See :data:`GRAIN_CLASSES` and the module docstring.
    diameter : float, default 1.0
        :math:`\sigma_1` for classes A and B; the scale of the default diameter
        distribution for C and D (and of the default elongation distribution of D
        when ``elongation`` is 0) [length].
    diameter2 : float, optional
        :math:`\sigma_2` for class B (required, must differ from ``diameter``). Not
        allowed for C and D; for A it may only repeat ``diameter``.
    elongation : float, default 0.0
        :math:`e` for classes A, B, C; the mean of the default distribution for D [length].
    diameter_distribution : callable ``(rng, size) -> (size,) array``, optional
        Classes C and D only. Default uniform on ``[0.8, 1.2] * diameter``.
    elongation_distribution : callable ``(rng, size) -> (size,) array``, optional
        Class D only. Default uniform on ``[0, 2 * elongation]`` (``[0, diameter]`` if
        ``elongation`` is 0).
    rng : numpy.random.Generator or int, optional
        Required for classes C and D; unused (but still checked) for A and B.
    **grain_kwargs
        Passed to every :class:`~granular.grains.shapes.Dimer`: ``density``, ``mass``
        (the paper gives every grain the same ``mass``), ``mass_model``, ``material``.

    Returns
    -------
    list of Dimer, length ``n``
        Grains with identical parameters are the same (immutable) object.

    Raises
    ------
    GranularError
        For an unknown class, invalid sizes, a missing or wrong ``rng``, class B with
        equal diameters, or an option that the class does not use.

    Example
    -------
    >>> import numpy as np
    >>> from granular.grains import dimer_population
    >>> b = dimer_population(4, "B", diameter=1.0, diameter2=0.5, elongation=0.3)
    >>> b[0].diameters.tolist(), b[0] is b[3]
    ([1.0, 0.5], True)
    >>> c = dimer_population(1000, "C", elongation=0.5, rng=np.random.default_rng(1))
    >>> d = np.array([g.diameters for g in c])
    >>> bool(d.min() >= 0.8 and d.max() <= 1.2), {g.elongation for g in c}
    (True, {0.5})
    """
    if isinstance(n, bool) or not isinstance(n, Integral) or not 0 <= n <= MAX_POPULATION:
        raise GranularError(f"{_OWNER}: n must be an integer in [0, {MAX_POPULATION:_}], got {n!r}; "
                            "pass the number of grains")
    n = int(n)
    if not isinstance(grain_class, str) or grain_class.upper() not in GRAIN_CLASSES:
        raise GranularError(f"{_OWNER}: unknown grain_class {grain_class!r}; choose one of "
                            f"{sorted(GRAIN_CLASSES)} (see GRAIN_CLASSES)")
    cls = grain_class.upper()
    d1 = check_positive(_OWNER, "diameter", diameter, fix="pass a positive, finite diameter [length]")
    e = check_elongation(_OWNER, elongation)
    random_class = cls in ("C", "D")

    def refuse(name, value, why):
        if value is not None:
            raise GranularError(f"{_OWNER}: {name} is not used by class {cls} ({why}), got {value!r}; "
                                f"drop {name} or choose another grain_class")

    if cls in ("A", "B"):
        refuse("diameter_distribution", diameter_distribution, "its diameters are constant")
    if cls != "D":
        refuse("elongation_distribution", elongation_distribution, "its elongation is constant")
    if random_class:
        refuse("diameter2", diameter2, "both diameters are drawn from diameter_distribution")
        if rng is None:
            raise GranularError(f"{_OWNER}: rng must be given for the random class {cls}, got None; "
                                "pass rng=np.random.default_rng(seed) or an int seed (no global random state is used)")
    if rng is not None:
        rng = as_generator(rng)
    unknown = sorted(set(grain_kwargs) - _GRAIN_KEYWORDS)
    if unknown:
        raise GranularError(f"{_OWNER}: unknown keyword(s) {unknown} for the grains; "
                            f"choose from {sorted(_GRAIN_KEYWORDS)}")

    if cls == "A":
        if diameter2 is not None:
            d2 = check_positive(_OWNER, "diameter2", diameter2, fix="pass a positive, finite diameter2")
            if d2 != d1:
                raise GranularError(f"{_OWNER}: class A needs diameter2 == diameter, got diameter={d1!r} and "
                                    f"diameter2={diameter2!r}; drop diameter2 or use grain_class='B'")
        sizes = np.full((n, 2), d1)
        elong = np.full(n, e)
    elif cls == "B":
        if diameter2 is None:
            raise GranularError(f"{_OWNER}: class B needs diameter2 (sigma2 != sigma1), got None; "
                                "pass diameter2=... different from diameter")
        d2 = check_positive(_OWNER, "diameter2", diameter2, fix="pass a positive, finite diameter2")
        if d2 == d1:
            raise GranularError(f"{_OWNER}: class B needs diameter2 != diameter, got diameter={d1!r} and "
                                f"diameter2={diameter2!r}; pass different diameters or use grain_class='A'")
        sizes = np.tile([d1, d2], (n, 1))
        elong = np.full(n, e)
    else:
        if diameter_distribution is None:
            def diameter_distribution(g, size):
                return g.uniform(0.8 * d1, 1.2 * d1, size)
        sizes = _draw("diameter_distribution", diameter_distribution, rng, 2 * n).reshape(n, 2)
        if cls == "C":
            elong = np.full(n, e)
        else:
            if elongation_distribution is None:
                top = 2.0 * e if e > 0 else d1

                def elongation_distribution(g, size):
                    return g.uniform(0.0, top, size)
            elong = _draw("elongation_distribution", elongation_distribution, rng, n)

    cache: dict[tuple[float, float, float], Dimer] = {}
    grains = []
    for (s1, s2), ek in zip(sizes.tolist(), elong.tolist()):
        key = (s1, s2, ek)
        grain = cache.get(key)
        if grain is None:
            grain = cache[key] = Dimer(ek, s1, s2, **grain_kwargs)
        grains.append(grain)
    return grains


# ====================================================================== polydisperse disks
class DiameterDistribution:
    r"""A distribution of disk diameters :math:`d > 0` with closed-form moments; the base of the shipped ones.

    A subclass gives :meth:`moment` (:math:`\langle d^k\rangle`, exact) and :meth:`sample`
    (``size`` draws from a :class:`numpy.random.Generator`); the base derives

    .. math:: \langle d\rangle = m_1, \qquad \operatorname{Var} d = m_2 - m_1^2, \qquad
              \text{polydispersity } \delta = \sqrt{\operatorname{Var} d}/\langle d\rangle

    with :math:`m_k = \langle d^k\rangle`, and checks every sample (``size`` finite values > 0).
    Calling the distribution, ``dist(rng, size)``, is :meth:`sample`: the form of the
    ``diameter_distribution`` argument of :func:`dimer_population`.

    Attributes (properties)
    -----------------------
    mean, variance, std, polydispersity : float
        :math:`\langle d\rangle` [length], :math:`\operatorname{Var} d` [length^2], its square root
        [length] and :math:`\delta` (dimensionless).
    mean_area : float
        :math:`\pi\langle d^2\rangle/4`, the mean disk area [length^2]: ``n * mean_area / box_area``
        is the expected packing fraction of ``n`` disks.
    minimum, maximum : float
        The bounds of the support [length] (0 and inf for an unbounded distribution).

    Example
    -------
    >>> from granular.grains import UniformDiameters
    >>> u = UniformDiameters(0.8, 1.2)
    >>> u.mean, round(u.variance * 12, 12), round(u.mean_area, 6)    # (a+b)/2, (b-a)^2 / 12
    (1.0, 0.16, 0.795870)
    """

    def moment(self, k: int) -> float:
        r""":math:`\langle d^k\rangle` [length^k] for an integer ``k >= 0`` (exact)."""
        raise NotImplementedError

    def _sample(self, rng: np.random.Generator, size: int) -> np.ndarray:
        raise NotImplementedError

    def sample(self, rng, size: int) -> np.ndarray:
        """``size`` diameters, shape ``(size,)`` float64, drawn with ``rng`` (a Generator or an int seed).

        The same generator state gives the same diameters; nothing else is drawn from ``rng``.
        """
        owner = type(self).__name__
        if isinstance(size, bool) or not isinstance(size, Integral) or not 0 <= size <= MAX_POPULATION:
            raise GranularError(f"{owner}: size must be an integer in [0, {MAX_POPULATION:_}], got {size!r}; "
                                "pass the number of diameters to draw")
        d = np.asarray(self._sample(as_generator(rng, owner), int(size)), dtype=np.float64)
        return check_array(owner, "sampled diameters", d, (int(size),), positive=True,
                           fix="a DiameterDistribution must draw finite diameters > 0")

    __call__ = sample

    def _check_k(self, k) -> int:
        if isinstance(k, bool) or not isinstance(k, Integral) or k < 0:
            raise GranularError(f"{type(self).__name__}.moment: k must be an integer >= 0, got {k!r}; "
                                "pass e.g. k=2 for <d^2>")
        return int(k)

    @property
    def mean(self) -> float:
        return self.moment(1)

    @property
    def variance(self) -> float:
        m1 = self.moment(1)
        return max(self.moment(2) - m1 * m1, 0.0)

    @property
    def std(self) -> float:
        return math.sqrt(self.variance)

    @property
    def polydispersity(self) -> float:
        return self.std / self.mean

    @property
    def mean_area(self) -> float:
        return 0.25 * math.pi * self.moment(2)

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self._params().items())
        return f"{type(self).__name__}({args})"

    def __eq__(self, other) -> bool:
        return type(other) is type(self) and other._params() == self._params()

    def __hash__(self) -> int:
        return hash((type(self).__name__, tuple(self._params().items())))

    def _params(self) -> dict:
        raise NotImplementedError


class BidisperseDiameters(DiameterDistribution):
    r"""Two sizes: a number fraction :math:`f` of small disks of diameter :math:`d_s`, the rest :math:`\lambda d_s`.

    .. math::
        \langle d^k\rangle = f\,d_s^k + (1-f)\,(\lambda d_s)^k, \qquad
        \langle d\rangle = d_s\,[f + (1-f)\lambda], \qquad
        \operatorname{Var} d = f(1-f)\,(\lambda - 1)^2 d_s^2

    The classic frictionless jamming mixture is ``size_ratio=1.4, fraction=0.5`` (O'Hern et al.
    2003): two sizes keep a 2D packing from crystallising.

    A sample of ``size`` diameters holds exactly :math:`\operatorname{round}(f \cdot` ``size``:math:`)`
    small disks (rounded half up), in an order drawn with ``rng`` (a random permutation), so the
    number fraction is exact to one grain and the mean and variance above hold to :math:`O(1/n)`.

    Parameters
    ----------
    diameter : float, default 1.0
        :math:`d_s`, the small diameter [length], > 0.
    size_ratio : float, default 1.4
        :math:`\lambda = d_l/d_s`, >= 1 (1 is one size).
    fraction : float, default 0.5
        :math:`f`, the number fraction of small disks, in [0, 1].

    Example
    -------
    >>> import numpy as np
    >>> from granular.grains import BidisperseDiameters
    >>> b = BidisperseDiameters(diameter=1.0, size_ratio=2.0, fraction=0.25)
    >>> b.mean, b.variance, b.maximum                 # 0.25 + 0.75 * 2, 0.25 * 0.75 * 1
    (1.75, 0.1875, 2.0)
    >>> d = b(np.random.default_rng(0), 8)
    >>> int(np.sum(d == 1.0)), float(d.mean())        # exactly 2 small of 8
    (2, 1.75)
    >>> BidisperseDiameters(size_ratio=0.7)
    Traceback (most recent call last):
    ...
    granular.errors.GranularError: BidisperseDiameters: size_ratio must be >= 1 (large over small diameter), got 0.7; ...
    """

    def __init__(self, diameter=1.0, size_ratio=1.4, fraction=0.5):
        owner = type(self).__name__
        self.diameter = check_positive(owner, "diameter", diameter,
                                       fix="pass the small disks' diameter, a positive, finite length")
        ratio = check_positive(owner, "size_ratio", size_ratio, fix="pass the large over small diameter, >= 1")
        if ratio < 1.0:
            raise GranularError(f"{owner}: size_ratio must be >= 1 (large over small diameter), got {size_ratio!r}; "
                                f"pass size_ratio={1.0 / ratio:.4g} with diameter={self.diameter * ratio:.4g} (the "
                                "small diameter) for the same mixture")
        self.size_ratio = ratio
        f = check_nonnegative(owner, "fraction", fraction, fix="pass the number fraction of small disks, in [0, 1]")
        if f > 1.0:
            raise GranularError(f"{owner}: fraction must be in [0, 1] (the number fraction of small disks), got "
                                f"{fraction!r}; pass e.g. fraction=0.5 for a 50:50 mixture")
        self.fraction = f

    @property
    def large_diameter(self) -> float:
        r""":math:`\lambda d_s` [length]."""
        return self.size_ratio * self.diameter

    @property
    def minimum(self) -> float:
        return self.diameter if self.fraction > 0 else self.large_diameter

    @property
    def maximum(self) -> float:
        return self.large_diameter if self.fraction < 1 else self.diameter

    def moment(self, k: int) -> float:
        k = self._check_k(k)
        return self.fraction * self.diameter ** k + (1.0 - self.fraction) * self.large_diameter ** k

    def small_count(self, size: int) -> int:
        """The number of small disks in a sample of ``size``: :math:`\\lfloor f\\,size + 1/2\\rfloor`."""
        return int(math.floor(self.fraction * size + 0.5))

    def _sample(self, rng, size):
        d = np.full(size, self.large_diameter)
        d[:self.small_count(size)] = self.diameter
        return rng.permutation(d)

    def _params(self):
        return {"diameter": self.diameter, "size_ratio": self.size_ratio, "fraction": self.fraction}


class UniformDiameters(DiameterDistribution):
    r"""Diameters uniform on :math:`[a, b]`.

    .. math::
        \langle d^k\rangle = \frac{b^{k+1} - a^{k+1}}{(k+1)(b-a)}, \qquad
        \langle d\rangle = \frac{a+b}{2}, \qquad \operatorname{Var} d = \frac{(b-a)^2}{12}

    (for :math:`a = b` every diameter is :math:`a`). The default of the dimer classes C and D is
    ``UniformDiameters(0.8, 1.2)``: :math:`\pm 20\%` about 1, polydispersity
    :math:`0.2/\sqrt3 = 0.115`.

    Parameters
    ----------
    minimum, maximum : float
        :math:`a` and :math:`b` [length], with :math:`0 < a \le b`.

    Example
    -------
    >>> import numpy as np
    >>> from granular.grains import UniformDiameters
    >>> u = UniformDiameters(1.0, 2.0)
    >>> u.mean, round(u.variance, 12), round(u.moment(2), 12)       # 3/2, 1/12, (8 - 1)/3
    (1.5, 0.083333333333, 2.333333333333)
    >>> d = u(np.random.default_rng(0), 1000)
    >>> bool(d.min() >= 1.0 and d.max() <= 2.0)
    True
    """

    def __init__(self, minimum, maximum):
        owner = type(self).__name__
        a = check_positive(owner, "minimum", minimum, fix="pass the smallest diameter, a positive, finite length")
        b = check_positive(owner, "maximum", maximum, fix="pass the largest diameter, a positive, finite length")
        if b < a:
            raise GranularError(f"{owner}: maximum must be >= minimum, got minimum={minimum!r} and maximum={maximum!r}; "
                                "swap them")
        self._a, self._b = a, b

    @property
    def minimum(self) -> float:
        return self._a

    @property
    def maximum(self) -> float:
        return self._b

    def moment(self, k: int) -> float:
        k = self._check_k(k)
        a, b = self._a, self._b
        if b == a:
            return a ** k
        return (b ** (k + 1) - a ** (k + 1)) / ((k + 1) * (b - a))

    def _sample(self, rng, size):
        return rng.uniform(self._a, self._b, size)

    def _params(self):
        return {"minimum": self._a, "maximum": self._b}


#: the largest polydispersity :class:`LogNormalDiameters` accepts (its tail then reaches ~60 mean diameters)
MAX_LOGNORMAL_POLYDISPERSITY = 1.0


class LogNormalDiameters(DiameterDistribution):
    r"""Log-normal diameters: :math:`\ln d` is normal with mean :math:`\mu` and standard deviation :math:`s`.

    Given by the mean diameter :math:`\bar d` and the polydispersity :math:`\delta` (the
    coefficient of variation, standard deviation over mean):

    .. math::
        s^2 = \ln(1 + \delta^2), \qquad \mu = \ln\bar d - s^2/2, \qquad
        \langle d^k\rangle = e^{k\mu + k^2 s^2/2}

    so :math:`\langle d\rangle = e^{\mu + s^2/2} = \bar d` and
    :math:`\operatorname{Var} d = (e^{s^2} - 1)\,e^{2\mu + s^2} = \delta^2\bar d^2`. The
    distribution is unbounded above: the neighbour search, the placement cells and the time step
    follow the largest and smallest disk actually drawn, so a wide distribution costs; the
    polydispersity is limited to :data:`MAX_LOGNORMAL_POLYDISPERSITY`.

    Parameters
    ----------
    mean : float, default 1.0
        :math:`\bar d` [length], > 0.
    polydispersity : float, default 0.2
        :math:`\delta`, in (0, 1].

    Example
    -------
    >>> import math
    >>> from granular.grains import LogNormalDiameters
    >>> g = LogNormalDiameters(mean=2.0, polydispersity=0.1)
    >>> round(g.mean, 12), round(g.std, 12), round(g.sigma, 6) == round(math.sqrt(math.log(1.01)), 6)
    (2.0, 0.2, True)
    """

    def __init__(self, mean=1.0, polydispersity=0.2):
        owner = type(self).__name__
        self._mean = check_positive(owner, "mean", mean, fix="pass the mean diameter, a positive, finite length")
        p = check_positive(owner, "polydispersity", polydispersity,
                           fix="pass the standard deviation over the mean diameter, in (0, 1]; for one size use Disk")
        if p > MAX_LOGNORMAL_POLYDISPERSITY:
            raise GranularError(f"{owner}: polydispersity must be <= {MAX_LOGNORMAL_POLYDISPERSITY} (the standard "
                                f"deviation over the mean), got {polydispersity!r}; wider log-normal mixtures put "
                                "disks of tens of mean diameters in the box: pass a smaller polydispersity")
        self._poly = p
        #: :math:`s`, the standard deviation of :math:`\ln d`
        self.sigma = math.sqrt(math.log1p(p * p))
        #: :math:`\mu`, the mean of :math:`\ln d`
        self.mu = math.log(self._mean) - 0.5 * self.sigma ** 2

    minimum = 0.0
    maximum = math.inf

    @property
    def median(self) -> float:
        r""":math:`e^\mu` [length]."""
        return math.exp(self.mu)

    def moment(self, k: int) -> float:
        k = self._check_k(k)
        return math.exp(k * self.mu + 0.5 * k * k * self.sigma ** 2)

    def _sample(self, rng, size):
        return rng.lognormal(self.mu, self.sigma, size)

    def _params(self):
        return {"mean": self._mean, "polydispersity": self._poly}


_DISK_KEYWORDS = frozenset({"density", "material"})


def disk_population(n, diameters, *, rng=None, density=None, material=0, **unknown) -> list[Disk]:
    r"""Build ``n`` disks with diameters drawn from ``diameters`` and one areal density.

    Each disk has mass :math:`m = \rho\pi d^2/4` and moment of inertia :math:`I = m d^2/8`
    (:class:`~granular.grains.shapes.Disk`); disks of equal diameter are one shared template.

    Parameters
    ----------
    n : int
        Number of disks, in [0, 10 000 000].
    diameters : DiameterDistribution or callable ``(rng, size) -> (size,) array``
        :class:`BidisperseDiameters`, :class:`UniformDiameters`, :class:`LogNormalDiameters`,
        or your own callable (its values must be finite and > 0).
    rng : numpy.random.Generator or int
        Required: the seed of the draw (the same seed gives the same population).
    density : float, optional
        :math:`\rho` [mass/length^2], default 1.0. A mass per grain is refused: grains of
        different sizes with one mass would have different densities.
    material : int, default 0
        The material index of every disk.
    **unknown
        Refused with a clear error (a ``mass``: grains of different sizes with one mass would have
        different densities; pass ``density``).

    Returns
    -------
    list of Disk, length ``n``

    Example
    -------
    >>> from granular.grains import LogNormalDiameters, disk_population
    >>> disks = disk_population(3, LogNormalDiameters(1.0, 0.2), rng=5, density=2.0)
    >>> [round(g.mass / (2.0 * 3.141592653589793 * g.diameter ** 2 / 4), 12) for g in disks]
    [1.0, 1.0, 1.0]
    >>> disk_population(3, LogNormalDiameters(), rng=5, mass=1.0)
    Traceback (most recent call last):
    ...
    granular.errors.GranularError: disk_population: unknown keyword(s) ['mass'] for the disks (disks of ... density= ...
    """
    owner = "disk_population"
    if isinstance(n, bool) or not isinstance(n, Integral) or not 0 <= n <= MAX_POPULATION:
        raise GranularError(f"{owner}: n must be an integer in [0, {MAX_POPULATION:_}], got {n!r}; "
                            "pass the number of disks")
    unknown = sorted(unknown)
    if unknown:
        hint = (" (disks of different sizes share one areal density; pass density= instead of a mass)"
                if "mass" in unknown else "")
        raise GranularError(f"{owner}: unknown keyword(s) {unknown} for the disks{hint}; "
                            f"choose from {sorted(_DISK_KEYWORDS)}")
    if rng is None:
        raise GranularError(f"{owner}: rng must be given, got None; pass rng=np.random.default_rng(seed) or an int "
                            "seed (no global random state is used)")
    rng = as_generator(rng, owner)
    if isinstance(diameters, DiameterDistribution):
        d = diameters.sample(rng, int(n))
    elif callable(diameters):
        d = check_array(owner, "values returned by diameters", diameters(rng, int(n)), (int(n),), positive=True,
                        fix="diameters(rng, size) must return `size` finite values > 0")
    else:
        raise GranularError(f"{owner}: diameters must be a DiameterDistribution or a callable (rng, size) -> array, "
                            f"got {diameters!r}; pass e.g. BidisperseDiameters(1.0, 1.4, 0.5)")
    cache: dict[float, Disk] = {}
    grains = []
    for dk in d.tolist():
        grain = cache.get(dk)
        if grain is None:
            grain = cache[dk] = Disk(dk, density=density, material=material)
        grains.append(grain)
    return grains
