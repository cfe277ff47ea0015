//! The seed papers' tables, compiled into the binary (`datasets/tables/*.csv`, see its
//! README), so a `bellows` copied to a rig PC has them. They are parsed once, through
//! the project's one table reader, by `validate::paper`.

/// One seed table: its file name (for messages) and its text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SeedTable {
    /// The file name under `datasets/tables/`.
    pub name: &'static str,
    /// The CSV text.
    pub text: &'static str,
}

macro_rules! table {
    ($name:literal) => {
        SeedTable { name: $name, text: include_str!(concat!("../tables/", $name)) }
    };
}

/// Cai & Gu 2013, Table 1: SRI1R230a load capacity (kg) by height (mm) and pressure (MPa).
pub const CAI_GU_TABLE1: SeedTable = table!("cai_gu_table1_load_capacity.csv");
/// Cai & Gu 2013, Table 2: weighted level Leq (dB) per seat and speed, experiment and simulation.
pub const CAI_GU_TABLE2: SeedTable = table!("cai_gu_table2_leq.csv");
/// Cai & Gu 2013, Table 3: maximum seat acceleration (m/s²) on the pulse road.
pub const CAI_GU_TABLE3: SeedTable = table!("cai_gu_table3_pulse_max.csv");
/// Li & McLean: the quarter-car and tandem parameters.
pub const LI_MCLEAN_QUARTER_CAR: SeedTable = table!("li_mclean_quarter_car.csv");
