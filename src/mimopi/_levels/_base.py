"""The interface every certificate level implements, and its default batched kernel (a loop over certify)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._gains import PIGains
from ._batched import OriginJacobians
from ._kernel import BatchColumns, BatchKernel


class CertificateLevel:
    """A sufficient condition for gamma-dissipativity: one object, one gain or many.

    Subclasses set ``name`` (what :func:`mimopi.certify` looks it up by, see
    ``register_level``) and implement :meth:`certify`; a level that can
    certify many gains at once also implements :meth:`batch_kernel`. A
    subclass that overrides :meth:`certify` but not :meth:`batch_kernel`
    gets the default kernel (a loop over its own :meth:`certify`), never its
    parent's kernel, which would compute the parent's condition.

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> class Lyapunov2(mp.LyapunovLevel):
    ...     name = "lyapunov-2"
    >>> uav = uav_guidance()
    >>> c = Lyapunov2().certify(uav, K_STAR, REGIONS["Omega1"])
    >>> round(c.gamma, 3)
    3.779
    >>> print(round(float(Lyapunov2().certify_batch(uav, K_STAR.K[None], REGIONS["Omega1"]).gamma[0]), 3))
    3.779
    """

    name = "base"
    #: The conventions the level takes (``make_level`` passes ``convention`` only to levels with several).
    conventions = ("theorem",)
    #: Whether tuning re-certifies its result at this level too (its table of every level); False for a
    #: level that solves other levels' problems first and costs several of them.
    compared = True

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "certify" in cls.__dict__ and "batch_kernel" not in cls.__dict__:
            cls.batch_kernel = CertificateLevel.batch_kernel

    def certify(self, plant, K, region):  # pragma: no cover - interface
        """Test this level's sufficient condition for gains ``K`` on ``region``.

        Parameters
        ----------
        plant : Plant
            The controlled plant.
        K : PIGains or array_like (m, n + p)
            The gains ``[K_P, K_I]``.
        region : Box
            The region of errors (with an input box, the inputs too) the condition must hold on.

        Returns
        -------
        Certificate
            ``gamma`` and the storage ``P`` when the condition holds, else ``feasible=False`` and the
            ``reason``.
        """
        raise NotImplementedError

    def batch_kernel(self, plant, region):
        """The part of this level's certificates on ``region`` that does not depend on the gains.

        The default loops over :meth:`certify` in process (a kernel that is not portable); a level that
        can certify a stack of gains at once overrides it.

        Parameters
        ----------
        plant : Plant
            The controlled plant.
        region : Box
            The region of the certificates.

        Returns
        -------
        BatchKernel
            ``kernel(K)`` certifies gains ``K`` (NK, m, q), equal to :meth:`certify` per gain.
        """
        return LoopKernel(self, plant, region, OriginJacobians.of(plant))

    def certify_batch(self, plant, K, region):
        """:meth:`certify` for a stack of gains at once: ``batch_kernel(plant, region)(K)``.

        Parameters
        ----------
        plant : Plant
            The controlled plant.
        K : array_like (NK, m, n + p)
            Stacked gains ``[K_P, K_I]``, one per row.
        region : Box
            The region of the certificates.

        Returns
        -------
        BatchColumns
            One entry per gain (``gamma`` is inf where the condition fails).
        """
        return self.batch_kernel(plant, region)(np.asarray(K, dtype=float))

    def __repr__(self):
        return f"{type(self).__name__}()"


@dataclass(frozen=True, eq=False)
class LoopKernel(BatchKernel):
    """The default kernel: the level's own :meth:`~CertificateLevel.certify` per gain, in process.

    It holds the plant (which may be built from closures), so it is not
    portable: batches run it in process, one gain per call.
    """

    level: object
    plant: object
    region: object
    origin: OriginJacobians

    portable = False

    def __call__(self, K):
        certificates = [self.level.certify(self.plant, PIGains.from_stacked(k, self.plant.n), self.region) for k in K]
        # I_K does not depend on the level: the batched origin gives it.
        return BatchColumns.from_certificates(certificates, self.origin.at(K).I)
