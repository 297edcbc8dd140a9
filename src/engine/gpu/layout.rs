//! The kernels' interface as the host sees it: the step's source (static text composed
//! from the shader files, no templating), its bindings by name, the control block's
//! slots and the indirect arguments' offsets. Each constant here has a twin of the same
//! name in shaders/step/bindings.wgsl (`CTRL_*`, `ARGS_*`, `@binding(N) var ... name`);
//! the test below reads the WGSL and holds the two equal.

/// The laws: their combination and one file per sub-model (src/model/laws/'s twins).
#[macro_export]
#[doc(hidden)]
macro_rules! laws_source {
    () => {
        concat!(
            include_str!("../../../shaders/laws.wgsl"),
            include_str!("../../../shaders/laws/normal.wgsl"),
            include_str!("../../../shaders/laws/damping.wgsl"),
            include_str!("../../../shaders/laws/tangential.wgsl"),
            include_str!("../../../shaders/laws/capillary.wgsl"),
            include_str!("../../../shaders/laws/lubrication.wgsl"),
            include_str!("../../../shaders/laws/rolling.wgsl"),
        )
    };
}

/// The step's source after its two precision preludes (`preal` for positions, `real`
/// for the rest): the laws' library, the drum's walls, the step's interface and its
/// phases, one file each.
macro_rules! step_source {
    ($position:literal, $real:literal) => {
        concat!(
            include_str!(concat!("../../../shaders/", $position)),
            include_str!(concat!("../../../shaders/", $real)),
            laws_source!(),
            include_str!("../../../shaders/drum.wgsl"),
            include_str!("../../../shaders/step/bindings.wgsl"),
            include_str!("../../../shaders/mesh.wgsl"),
            include_str!("../../../shaders/step/integrate.wgsl"),
            include_str!("../../../shaders/step/lists.wgsl"),
            include_str!("../../../shaders/step/binning.wgsl"),
            include_str!("../../../shaders/step/reorder.wgsl"),
            include_str!("../../../shaders/step/bonds.wgsl"),
            include_str!("../../../shaders/step/forces.wgsl"),
            include_str!("../../../shaders/step/damping.wgsl"),
        )
    };
}

/// The step kernels in f32 (every adapter).
pub const STEP_SOURCE_F32: &str = step_source!("position_f32.wgsl", "real_f32.wgsl");
/// The same kernels with f64 positions and f32 forces (adapters with SHADER_F64).
pub const STEP_SOURCE_MIXED: &str = step_source!("position_f64.wgsl", "real_f32.wgsl");
/// The same kernels in f64 (adapters with SHADER_F64).
pub const STEP_SOURCE_F64: &str = step_source!("position_f64.wgsl", "real_f64.wgsl");

/// Declares `LawUniform` with these members and its field list (`FIELDS`, `offsets`),
/// so that the names the layout test compares are the struct's own.
macro_rules! law_uniform {
    ($($f:ident),* $(,)?) => {
        /// A member's laws' parameters as the kernels read them: bindings.wgsl's
        /// `LawUniform` in the positions' precision (`preal`), `T` = f32 or f64; the
        /// sub-models' tags are override constants (`NORMAL`, `DAMPING`, `TANGENTIAL`,
        /// `CAPILLARY`, `VISCOUS`). tests/gpu_layout.rs parses the WGSL with naga and holds
        /// its members' names, offsets and size to this struct's, in both precisions.
        #[repr(C)]
        #[derive(Clone, Copy, Debug, Default, PartialEq)]
        pub struct LawUniform<T> {
            $(pub $f: T,)*
        }

        impl<T> LawUniform<T> {
            /// The members in order, as named in the WGSL.
            pub const FIELDS: &'static [&'static str] = &[$(stringify!($f)),*];

            /// Each member's byte offset (`offset_of!`), in `FIELDS`' order.
            pub fn offsets() -> Vec<usize> {
                vec![$(std::mem::offset_of!(LawUniform<T>, $f)),*]
            }

            /// The same members through `g` (to f32).
            pub fn map<U>(self, g: impl Fn(T) -> U) -> LawUniform<U> {
                LawUniform { $($f: g(self.$f),)* }
            }

            /// The members in order.
            pub fn to_vec(self) -> Vec<T> {
                vec![$(self.$f),*]
            }
        }
    };
}

law_uniform!(
    kn,
    kt,
    gamma_n,
    gamma_t,
    friction,
    kappa,
    theta,
    viscosity,
    delta0,
    lambda_c,
    e_star,
    g_star,
    beta,
    rolling_friction,
    unused0,
    unused1,
);

impl LawUniform<f64> {
    /// The kernels' copy of the laws' parameters.
    pub fn of(prm: &crate::model::laws::LawParams) -> LawUniform<f64> {
        LawUniform {
            kn: prm.kn,
            kt: prm.kt,
            gamma_n: prm.gamma_n,
            gamma_t: prm.gamma_t,
            friction: prm.friction,
            kappa: prm.kappa,
            theta: prm.theta,
            viscosity: prm.viscosity,
            delta0: prm.delta0,
            lambda_c: prm.lambda_c,
            e_star: prm.e_star,
            g_star: prm.g_star,
            beta: prm.beta,
            rolling_friction: prm.rolling_friction,
            unused0: 0.0,
            unused1: 0.0,
        }
    }

    /// Its bytes in the positions' precision (every member one `preal`, no padding).
    pub fn bytes(self, f64: bool) -> Vec<u8> {
        let v = self.to_vec();
        if f64 {
            v.iter().flat_map(|x| x.to_le_bytes()).collect()
        } else {
            v.iter().flat_map(|&x| (x as f32).to_le_bytes()).collect()
        }
    }
}

/// The `VISCOUS` override of a treatment (laws/damping.wgsl's `VISCOUS_*`).
pub fn viscous_tag(v: crate::model::laws::Viscous) -> u32 {
    use crate::model::laws::Viscous;
    match v {
        Viscous::Exponential => 0,
        Viscous::Explicit => 1,
        Viscous::Split => 2,
    }
}

/// The sub-models' override constants `NORMAL`, `DAMPING`, `TANGENTIAL`, `CAPILLARY`,
/// `ROLLING`: the enums' values, which are the WGSL's tag constants (tests/gpu_layout.rs).
pub fn model_tags(prm: &crate::model::laws::LawParams) -> [u32; 5] {
    [prm.normal as u32, prm.damping as u32, prm.tangential as u32, prm.capillary as u32, prm.rolling as u32]
}

/// How a binding is declared.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    Uniform,
    ReadOnly,
    ReadWrite,
}

/// Group 0: every kernel's bindings, by name (the WGSL variable's), in binding order.
pub const GROUP0: [(&str, Access); 32] = [
    ("PM", Access::Uniform),
    ("pos", Access::ReadWrite),
    ("vel", Access::ReadWrite),
    ("omg", Access::ReadWrite),
    ("frc", Access::ReadWrite),
    ("trq", Access::ReadWrite),
    ("refp", Access::ReadWrite),
    ("props", Access::ReadWrite),
    ("ctrl", Access::ReadWrite),
    ("cell_count", Access::ReadWrite),
    ("cell_start", Access::ReadWrite),
    ("cell_items", Access::ReadWrite),
    ("nbr_count", Access::ReadWrite),
    ("nbr", Access::ReadWrite),
    ("hist", Access::ReadWrite),
    ("new_count", Access::ReadWrite),
    ("new_nbr", Access::ReadWrite),
    ("new_hist", Access::ReadWrite),
    ("turn", Access::ReadOnly),
    ("moved", Access::ReadWrite),
    ("nbonds", Access::ReadWrite),
    ("wall_hist", Access::ReadWrite),
    ("moved_u", Access::ReadWrite),
    ("orig", Access::ReadWrite),
    ("clock", Access::ReadWrite),
    ("E", Access::Uniform),
    ("member_of", Access::ReadOnly),
    ("damp_dv", Access::ReadWrite),
    ("row_start", Access::ReadOnly),
    ("roll", Access::ReadWrite),
    ("new_roll", Access::ReadWrite),
    ("wall_roll", Access::ReadWrite),
];

/// Most members of an ensemble (`MEMBERS_MAX` in bindings.wgsl: the size of the
/// parameters' uniform array).
pub const MEMBERS_MAX: usize = 64;

/// Where the host writes, in the `clock` buffer, each step's members due to re-sort
/// (`CLOCK_DUE`: two u32 bit masks a step of the submission).
pub const CLOCK_DUE: usize = 4;

/// Group 1, in the layouts of `decide` and `compact_bonds` only: the indirect arguments
/// (never storage and indirect in one dispatch) and the bonds compacted for the host.
pub const GROUP1: [(&str, Access); 2] = [("args", Access::ReadWrite), ("bond_out", Access::ReadWrite)];

/// The control block's slots (u32 indices; `CTRL_*` in bindings.wgsl).
pub mod ctrl {
    /// u32s in the block (the engine's 16 and MEMBER_WORDS a member, read back after
    /// every submission)
    pub const WORDS: usize = MEMBERS + MEMBER_WORDS * super::MEMBERS_MAX;
    pub const BYTES: u64 = 4 * WORDS as u64;
    /// the first unstable particle, `index << 2 | code` (1 non-finite, 2 moved more than
    /// its radius, 3 left the drum), or `u32::MAX`
    pub const UNSTABLE: usize = 1;
    /// particles whose rows ran out of slots
    pub const OVERFLOW: usize = 2;
    /// the most a full row wanted, in thousandths of its width
    pub const NEED: usize = 3;
    /// bonds compacted for the host by `compact_bonds`
    pub const BONDS: usize = 4;
    /// steps with a re-sort (of some member) so far
    pub const RESORTS: usize = 6;
    /// steps with a list build (of some member) so far
    pub const BUILDS: usize = 13;
    /// where the members' words start
    pub const MEMBERS: usize = 16;
    pub const MEMBER_WORDS: usize = 4;
    /// a member's words (from `member(m)`): some particle moved past half the skin (1:
    /// rebuild at the next `decide`), this step's build (0, 1, 2: with a re-sort), its
    /// builds and re-sorts so far
    pub const M_MOVED: usize = 0;
    pub const M_BUILD: usize = 1;
    pub const M_BUILDS: usize = 2;
    pub const M_RESORTS: usize = 3;

    /// Member m's first word.
    pub const fn member(m: usize) -> usize {
        MEMBERS + MEMBER_WORDS * m
    }

    /// A slot's byte offset, for writes and reads of one slot.
    pub const fn offset(slot: usize) -> u64 {
        4 * slot as u64
    }
}

/// The indirect arguments: each entry is x, 1, 1 workgroups at this u32 index
/// (`ARGS_*` in bindings.wgsl), written by `decide`.
pub mod args {
    pub const BYTES: u64 = 64;
    /// a group per WG particles (zero without a rebuild)
    pub const PARTICLES: usize = 0;
    /// the cell scan's groups
    pub const CELLS: usize = 3;
    /// one group
    pub const ONE: usize = 6;
    /// as PARTICLES, at a re-sorting build only
    pub const SORT_PARTICLES: usize = 9;
    /// as CELLS, at a re-sorting build only
    pub const SORT_CELLS: usize = 12;

    /// An entry's byte offset, for `dispatch_workgroups_indirect`.
    pub const fn offset(entry: usize) -> u64 {
        4 * entry as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `@group(g) @binding(b) var<...> name` declarations of the step's source.
    fn declared() -> Vec<(u32, u32, String, String)> {
        STEP_SOURCE_F32
            .lines()
            .filter_map(|l| {
                let l = l.trim().strip_prefix("@group(")?;
                let (g, rest) = l.split_once(')')?;
                let rest = rest.trim().strip_prefix("@binding(")?;
                let (b, rest) = rest.split_once(')')?;
                let rest = rest.trim().strip_prefix("var<")?;
                let (access, rest) = rest.split_once('>')?;
                let name = rest.trim().split(':').next()?.trim().to_string();
                Some((g.parse().ok()?, b.parse().ok()?, name, access.to_string()))
            })
            .collect()
    }

    /// `const NAME: u32 = Nu;` of the step's source.
    fn wgsl_const(name: &str) -> usize {
        let key = format!("const {name}: u32 = ");
        let line = STEP_SOURCE_F32.lines().find_map(|l| l.trim().strip_prefix(key.as_str()).map(str::to_string));
        let v = line.unwrap_or_else(|| panic!("{name} is not declared in the WGSL"));
        v.split('u').next().unwrap().parse().unwrap()
    }

    #[test]
    fn the_host_binds_what_the_kernels_declare() {
        let decl = declared();
        assert_eq!(decl.len(), GROUP0.len() + GROUP1.len(), "{decl:?}");
        for (g, b, name, access) in decl {
            let table: &[(&str, Access)] = if g == 0 { &GROUP0 } else { &GROUP1 };
            let (host, kind) = table[b as usize];
            assert_eq!(host, name, "group {g} binding {b}");
            let want = match kind {
                Access::Uniform => "uniform",
                Access::ReadOnly => "storage, read",
                Access::ReadWrite => "storage, read_write",
            };
            assert_eq!(access, want, "access of {name}");
        }
    }

    #[test]
    fn the_control_slots_and_arguments_are_the_kernels() {
        for (name, slot) in [
            ("CTRL_UNSTABLE", ctrl::UNSTABLE),
            ("CTRL_OVERFLOW", ctrl::OVERFLOW),
            ("CTRL_NEED", ctrl::NEED),
            ("CTRL_BONDS", ctrl::BONDS),
            ("CTRL_RESORTS", ctrl::RESORTS),
            ("CTRL_BUILDS", ctrl::BUILDS),
            ("CTRL_MEMBERS", ctrl::MEMBERS),
            ("MEMBER_WORDS", ctrl::MEMBER_WORDS),
            ("M_MOVED", ctrl::M_MOVED),
            ("M_BUILD", ctrl::M_BUILD),
            ("M_BUILDS", ctrl::M_BUILDS),
            ("M_RESORTS", ctrl::M_RESORTS),
            ("MEMBERS_MAX", MEMBERS_MAX),
            ("CLOCK_DUE", CLOCK_DUE),
            ("ARGS_PARTICLES", args::PARTICLES),
            ("ARGS_CELLS", args::CELLS),
            ("ARGS_ONE", args::ONE),
            ("ARGS_SORT_PARTICLES", args::SORT_PARTICLES),
            ("ARGS_SORT_CELLS", args::SORT_CELLS),
        ] {
            assert_eq!(wgsl_const(name), slot, "{name}");
        }
        assert!(ctrl::BUILDS < ctrl::WORDS && 4 * (args::SORT_CELLS as u64 + 3) <= args::BYTES);
    }
}
