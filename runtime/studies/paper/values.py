"""The published results of Fang & Zhang 2016, quoted once, with their source.

Every value and claim the paper report (:mod:`runtime.studies.paper.report`) sets beside
rotplate's numbers is here and nowhere else: the numbers of Table 1 as
printed (strings, so that the printed precision is known), the peak
deflections the text quotes for Figs. 2, 3 and 5, and the paper's words on
every figure of its results (original Chinese, and an English rendering).
Nothing here is computed.

Source: Fang Jianshi, Zhang Dingguo, "A high-order rigid-flexible coupling
model and frequency veering of a rotating cantilever thin plate" (in
Chinese, English abstract), Chinese Journal of Theoretical and Applied
Mechanics (Lixue Xuebao) 48(1), 2016, 173-180, doi 10.6052/0459-1879-15-194.
Sections, equations, tables and figures are numbered as in the paper.
"""
from __future__ import annotations

from dataclasses import dataclass
from decimal import Decimal

__all__ = ["CITATION", "DOI", "Quote", "Printed", "TABLE1", "TABLE1_OTHERS", "PEAKS", "CLAIMS", "VEERING",
           "SHAPE_SWAPS", "TIME_CASES", "MODAL_CASES"]

CITATION = ("Fang J S, Zhang D G. A high-order rigid-flexible coupling model and frequency veering of a "
            "rotating cantilever thin plate. Chinese Journal of Theoretical and Applied Mechanics, 2016, "
            "48(1): 173-180")
DOI = "10.6052/0459-1879-15-194"


@dataclass(frozen=True)
class Quote:
    """Where in the paper (``where``), its words (``text``) and an English rendering."""

    where: str
    text: str
    english: str


@dataclass(frozen=True)
class Printed:
    """A number as the paper prints it.  ``about``: the text says "about"
    (约为); otherwise the printed digits are exact to half a unit of the last one."""

    text: str
    unit: str
    source: Quote
    about: bool = False

    @property
    def value(self) -> float:
        return float(self.text)

    @property
    def half_ulp(self) -> float:
        """Half a unit of the last printed digit (the rounding of an exact value)."""
        exp = Decimal(self.text).as_tuple().exponent
        return 0.5 * 10.0 ** exp


# ---------------------------------------------------------------------------
# Table 1: first five dimensionless natural frequencies, square plate, delta = 0, 5 x 7 modes
# ---------------------------------------------------------------------------

_T1 = Quote("Table 1, columns 'Article' (本文)",
            "表 1 旋转薄板的前 5 阶无量纲固有频率的比较 ... 本文采用前 5×7 阶模态",
            "Table 1: comparison of the first five dimensionless natural frequencies (delta = 0); "
            "this paper uses the first 5 x 7 modes")

#: gamma -> the five frequencies of the column "Article", as printed.
TABLE1 = {
    1.0: tuple(Printed(v, "-", _T1) for v in ("3.5028", "8.5201", "21.419", "27.213", "31.076")),
    2.0: tuple(Printed(v, "-", _T1) for v in ("3.5842", "8.5380", "21.767", "27.245", "31.348")),
}

#: The two other methods of Table 1 (for context only): Yoo & Pierre 2003 (the
#: paper's ref. [12], composite beam functions, 5 x 7 modes) and Zhao, Tian & Hu
#: 2011 (ref. [13], absolute nodal coordinates).
TABLE1_OTHERS = {
    "Ref. [12] Yoo & Pierre 2003": {1.0: ("3.5156", "8.5328", "21.520", "27.353", "31.206"),
                                    2.0: ("3.5963", "8.5507", "21.865", "27.384", "31.477")},
    "Ref. [13] Zhao, Tian & Hu 2011": {1.0: ("3.6391", "8.5711", "21.469", "27.194", "31.068"),
                                       2.0: ("4.1007", "8.7552", "21.877", "27.284", "31.379")},
}

# ---------------------------------------------------------------------------
# Peak tip deflections quoted in the text (w at the midpoint of the free edge)
# ---------------------------------------------------------------------------

PEAKS = {
    "fig2": Printed("0.05", "m", Quote(
        "Sec. 3, on Fig. 2", "在加速旋转过程中, 薄板自由端面中点的最大变形位移约为 0.05 m",
        "during the spin-up the largest deflection of the midpoint of the free edge is about 0.05 m"),
        about=True),
    "fig3a": Printed("0.029", "m", Quote(
        "Sec. 3, on Fig. 3(a)", "在加载过程中, 柔性薄板自由端面中点的最大变形位移约为 0.029 m",
        "while the torque acts, the largest deflection of the midpoint of the free edge is about 0.029 m"),
        about=True),
    "fig3b": Printed("0.31", "m", Quote(
        "Sec. 3, on Fig. 3(b)", "高次耦合模型下薄板自由端面中点的最大变形位移约为 0.31 m, 已属大变形",
        "with the high-order coupling model the largest deflection of the midpoint of the free edge is "
        "about 0.31 m, already a large deflection"), about=True),
}

# ---------------------------------------------------------------------------
# What the paper says about each figure
# ---------------------------------------------------------------------------

CLAIMS = {
    "fig2": Quote("Sec. 3, on Fig. 2 (Omega_s = 20 rad/s, T = 5 s, 3 x 4 modes)",
                  "本文的高次耦合模型, 一次近似耦合模型与文献 [5] 的线性模型的仿真结果高度吻合",
                  "the high-order coupling model, the first-order approximate coupling model and the "
                  "linear model of ref. [5] agree closely (the linear model is foac under a prescribed spin)"),
    "fig3a": Quote("Sec. 3, on Fig. 3(a) (tau0 = 5 N m, T = 2 s)",
                   "在 tau0 = 5 N·m 时, 高次耦合模型与一次近似耦合模型的仿真结果高度吻合",
                   "at tau0 = 5 N m the high-order and the first-order approximate coupling models agree closely"),
    "fig3b": Quote("Sec. 3, on Fig. 3(b) (tau0 = 60 N m)",
                   "采用一次近似耦合模型的仿真结果很快发散, 而高次耦合模型的仿真结果依然收敛",
                   "the first-order approximate coupling model soon diverges, while the high-order coupling "
                   "model stays convergent"),
    "fig4": Quote("Sec. 3, eq. (19) and Fig. 4 (after the 60 N m pulse, t > 2 s)",
                  "当 t > 2 s 时, 中心刚体-柔性薄板系统即进入自由转动状态, 系统能量应该守恒, 即 T + U = const ... "
                  "系统动能和板的弹性势能之和恒等于常量",
                  "for t > 2 s the hub-plate system turns freely and its energy must be conserved, T + U = const; "
                  "the sum of the kinetic energy and the plate's strain energy stays constant"),
    "fig5": Quote("Sec. 3, on Fig. 5 (tau0 = 60 N m, hoc plate against the hoc beam of ref. [7])",
                  "采用板模型的最大变形位移稍小于采用梁模型的最大变形位移. 究其原因, 应该是薄板模型中引入泊松比所致",
                  "the largest deflection of the plate model is slightly smaller than that of the beam model, "
                  "which should be due to the Poisson ratio in the plate model"),
    "fig6": Quote("Sec. 4, on Fig. 6 (square plate, delta = 2, first eight frequencies, 5 x 7 modes)",
                  "(1) 相邻二阶模态间既出现了柔和的频率转向现象 ... 也出现了急剧的频率转向现象 ... "
                  "(2) 多阶模态间的传递性频率转向现象: 随角速度的增大, 比如, 第 8 阶、第 7 阶和第 6 阶模态之间出现连续的频率转向现象. "
                  "(3) 在非常小的速度区域内, 柔和的频率转向现象和急剧的频率转向现象几乎同时存在且相互交叉影响: "
                  "比如, 在 gamma 约为 13 ~ 15 区间内, 第 4、第 5 和第 6 阶模态间的频率转向现象",
                  "(1) adjacent modes show both mild and abrupt veering; (2) transitive veering among several "
                  "modes, e.g. modes 8, 7 and 6 veer one after another as the spin grows; (3) in a very small "
                  "range of spins mild and abrupt veering occur almost together and interact, e.g. modes 4, 5 "
                  "and 6 for gamma about 13 to 15"),
    "fig7_9": Quote("Sec. 4, on Figs. 7-9 (nodal lines of modes 4, 5 and 6 versus gamma)",
                    "在 gamma = 14.4 时, 第 4 阶模态为主弯模态; 而在 gamma = 14.5 时, 其已转变为主扭模态 ... "
                    "在 gamma = 14.4 时, 第 5 阶模态为主扭模态; 而在 gamma = 14.5 时, 其已转变为主弯模态 ... "
                    "这种转换似乎瞬间完成, 其过程并不是连续的 ... 对应于柔和频率转向区域内的第 5 阶和第 6 阶模态振型节线的变化过程则是连续的",
                    "at gamma = 14.4 mode 4 is bending-dominated, at 14.5 torsion-dominated; mode 5 the other way "
                    "round: the two shapes swap, apparently at once, not continuously; the nodal lines of modes 5 "
                    "and 6 in the mild veering region change continuously"),
    "fig9_transfer": Quote("Sec. 4, on Figs. 7-9 (transitive veering)",
                           "当 gamma = 12 时, 第 6 阶模态为主扭模态, 当 gamma = 13.4 时, 第 5 阶模态已转变为主扭模态, "
                           "当 gamma = 14.5 时, 第 4 阶模态也已转变为主扭模态",
                           "at gamma = 12 mode 6 is torsion-dominated, at gamma = 13.4 mode 5 has become "
                           "torsion-dominated, at gamma = 14.5 mode 4 has too: the torsion shape is handed from "
                           "mode 6 through mode 5 to mode 4"),
    "fig10": Quote("Sec. 4, on Fig. 10 (nodal lines of modes 5 and 6 of Figs. 8 and 9 overlaid)",
                   "连续变化的振型节线都经过两个固定点, 而不连续变化的振型节线 (gamma = 14.5 时的第 5 阶模态振型节线) "
                   "则明显偏离了这两个固定点",
                   "the continuously changing nodal lines all pass through two fixed points, while the "
                   "discontinuously changed one (mode 5 at gamma = 14.5) clearly leaves them"),
}

#: The veering events the paper names on Fig. 6: (modes, class, the spin it gives).
VEERING = (
    ((3, 4), "mild", Printed("4", "-", CLAIMS["fig6"], about=True)),
    ((5, 6), "mild", Printed("13.5", "-", CLAIMS["fig6"], about=True)),
    ((7, 8), "abrupt", Printed("3", "-", CLAIMS["fig6"], about=True)),
    ((6, 7), "abrupt", Printed("8.5", "-", CLAIMS["fig6"], about=True)),
    ((4, 5), "abrupt", Printed("14.5", "-", CLAIMS["fig6"], about=True)),
)

#: Shapes the paper names in Figs. 7-9: (mode, gamma, "bending" | "torsion").
#: Bending-like is symmetric about the centre line zeta = 1/2, torsion-like antisymmetric.
SHAPE_SWAPS = (
    (4, 14.4, "bending"), (4, 14.5, "torsion"),
    (5, 14.4, "torsion"), (5, 14.5, "bending"),
    (6, 12.0, "torsion"), (5, 13.4, "torsion"),
)

#: The shipped scenes that stand for the paper's time-domain cases.
TIME_CASES = {
    "fig2": ("spinup_hoc", "spinup_foac", "spinup_zero"),
    "fig3a": ("torque5_hoc", "torque5_foac"),
    "fig3b": ("torque60_hoc", "torque60_foac", "torque60_exact"),
    "fig4": ("torque60_hoc",),
    "fig5": ("fig5_plate", "fig5_beam"),
}
#: ... and its modal cases.
MODAL_CASES = {"table1": "table1_modal", "fig6": "fig6_veering"}
