r"""Populations of dimers: the four classes A-D of Gallas & Sokolowski (1993).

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
"""

from __future__ import annotations

from numbers import Integral

import numpy as np

from granular.errors import GranularError, check_array, check_positive
from granular.grains.shapes import Dimer, check_elongation

__all__ = ["GRAIN_CLASSES", "dimer_population", "as_generator"]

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
