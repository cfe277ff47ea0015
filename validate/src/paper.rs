//! The seed papers' tables, typed and parsed once from the text compiled into
//! `datasets::tables`, through the one table reader (`export::table`). Everything that
//! quotes a paper's number (the seed regression, the demo's index page, the tests)
//! takes it from here, so each number is typed once, in `datasets/tables/`.

use std::path::Path;
use std::sync::OnceLock;

use datasets::tables::{self, SeedTable};
use export::table::{Table, TextOptions, split_header};

/// A row of Cai & Gu's Table 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadCapacity {
    /// Assembly height, m.
    pub height_m: f64,
    /// Gauge pressure, Pa.
    pub pressure_pa: f64,
    /// Load capacity, kg.
    pub load_kg: f64,
}

/// A cell of Cai & Gu's Table 2 or 3: one seat at one speed.
#[derive(Debug, Clone, PartialEq)]
pub struct SeatCell {
    /// Vehicle speed, km/h.
    pub speed_kmh: f64,
    /// `front`, `rear_axle`/`middle` or `rear` (see `datasets/tables/README.md`).
    pub seat: String,
    /// The paper's experiment.
    pub experiment: f64,
    /// The paper's simulation.
    pub simulation: f64,
}

/// A value in a header's unit to SI (the kg of Table 1 kept as kg). Millimetres are
/// divided, not multiplied by 1e-3, so 415 mm is the double nearest 0.415 m.
fn to_si(t: &SeedTable, header: &str, v: f64) -> f64 {
    match split_header(header).1 {
        "mm" => v / 1e3,
        "MPa" => v * 1e6,
        "" | "kg" | "km/h" | "dB" | "m/s^2" | "m" | "N/m" | "kg/s" => v,
        other => panic!("{}: unit `{other}` in the header `{header}`", t.name),
    }
}

fn parse(t: &SeedTable) -> Table {
    Table::parse(Path::new(t.name), t.text, &TextOptions::default()).expect("the seed tables parse (tested)")
}

/// Column `i` in SI.
fn column(t: &SeedTable, table: &Table, i: usize) -> Vec<f64> {
    let h = &table.headers[i];
    table
        .numbers(i)
        .expect("the seed tables' number columns hold numbers (tested)")
        .iter()
        .map(|v| to_si(t, h, *v))
        .collect()
}

/// Cai & Gu 2013, Table 1.
pub fn table1() -> &'static [LoadCapacity] {
    static ROWS: OnceLock<Vec<LoadCapacity>> = OnceLock::new();
    ROWS.get_or_init(|| {
        let t = &tables::CAI_GU_TABLE1;
        let table = parse(t);
        let (h, p, l) = (column(t, &table, 0), column(t, &table, 1), column(t, &table, 2));
        (0..table.rows()).map(|k| LoadCapacity { height_m: h[k], pressure_pa: p[k], load_kg: l[k] }).collect()
    })
}

fn seat_cells(t: &SeedTable) -> Vec<SeatCell> {
    let table = parse(t);
    let (speed, seat) = (column(t, &table, 0), table.text(1));
    let (e, s) = (column(t, &table, 2), column(t, &table, 3));
    (0..table.rows())
        .map(|k| SeatCell { speed_kmh: speed[k], seat: seat[k].clone(), experiment: e[k], simulation: s[k] })
        .collect()
}

/// Cai & Gu 2013, Table 2 (Leq, dB; cells the paper leaves blank are absent).
pub fn table2() -> &'static [SeatCell] {
    static ROWS: OnceLock<Vec<SeatCell>> = OnceLock::new();
    ROWS.get_or_init(|| seat_cells(&tables::CAI_GU_TABLE2))
}

/// Cai & Gu 2013, Table 3 (maximum seat acceleration on the pulse road, m/s²).
pub fn table3() -> &'static [SeatCell] {
    static ROWS: OnceLock<Vec<SeatCell>> = OnceLock::new();
    ROWS.get_or_init(|| seat_cells(&tables::CAI_GU_TABLE3))
}

/// The cell of a seat table at `speed_kmh` and `seat`.
pub fn cell<'a>(table: &'a [SeatCell], speed_kmh: f64, seat: &str) -> Option<&'a SeatCell> {
    table.iter().find(|c| c.speed_kmh == speed_kmh && c.seat == seat)
}

/// Li & McLean's parameters by name (`unsprung_mass`, `tandem_axle_spacing`, ...), SI.
pub fn li_mclean(parameter: &str) -> Option<f64> {
    static ROWS: OnceLock<Vec<(String, f64)>> = OnceLock::new();
    let rows = ROWS.get_or_init(|| {
        let table = parse(&tables::LI_MCLEAN_QUARTER_CAR);
        let names = table.text(0);
        let values = table.numbers(1).expect("Li & McLean's values are numbers (tested)").to_vec();
        names.into_iter().zip(values).collect()
    });
    rows.iter().find(|(n, _)| n == parameter).map(|(_, v)| *v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use identify::model::vehicle::{QuarterCar, Tandem};

    /// Every table parses with the numbers of the paper in its first and last rows.
    #[test]
    fn seed_tables_parse() {
        let t1 = table1();
        assert_eq!(t1.len(), 15);
        assert_eq!(t1[0], LoadCapacity { height_m: 0.415, pressure_pa: 0.3e6, load_kg: 620.0 });
        assert_eq!(t1[14], LoadCapacity { height_m: 0.175, pressure_pa: 0.8e6, load_kg: 5200.0 });
        assert_eq!(cell(table2(), 50.0, "front").map(|c| c.simulation), Some(115.6));
        assert_eq!(table2().len(), 7, "the paper's blank cells are left out");
        assert_eq!(cell(table3(), 40.0, "rear").map(|c| c.experiment), Some(26.2));
        assert_eq!(table3().len(), 12);
    }

    /// The quarter-car table and the model carry the same numbers.
    #[test]
    fn li_mclean_table_matches_the_model() {
        let q = QuarterCar::li_mclean();
        let get = |k| li_mclean(k).unwrap_or_else(|| panic!("{k}"));
        assert_eq!(get("unsprung_mass"), q.unsprung_mass_kg);
        assert_eq!(get("sprung_mass"), q.sprung_mass_kg);
        assert_eq!(get("tyre_stiffness"), q.tyre_stiffness_n_m);
        assert_eq!(get("suspension_stiffness"), q.suspension_stiffness_n_m);
        assert_eq!(get("suspension_damping"), q.suspension_damping_n_s_m);
        assert_eq!(get("tandem_axle_spacing"), Tandem::li_mclean().spacing_m);
    }

    /// Cai & Gu's Table 1: the spring model's static load `p·Ae(h)/g` reproduces it
    /// in trend and magnitude, within 9 % everywhere but the one entry that breaks the
    /// table's own trend (1350 kg at 240 mm and 0.5 MPa, below the 1760 kg at 290 mm).
    #[test]
    fn spring_model_reproduces_the_load_capacity_table() {
        let s = identify::model::airspring::AirSpring::sri1r230a();
        for r in table1() {
            let got = r.pressure_pa * s.area_m2(r.height_m) / identify::model::G_M_S2;
            if r.height_m == 0.240 && r.pressure_pa == 0.5e6 {
                assert!(got > 1.5 * r.load_kg, "the outlier stays an outlier: {got:.0} kg");
                continue;
            }
            assert!((got / r.load_kg - 1.0).abs() < 0.09, "{r:?}: {got:.0} kg");
        }
    }

    /// Table 1 alone: the area fit flags exactly the one row that breaks the table's
    /// trend (240 mm, 0.5 MPa, 1350 kg), and the capacity computed from the fit
    /// reproduces the other rows within 10 %.
    #[test]
    fn table_one_fit_flags_its_outlier() {
        use identify::airspring_fit::{LoadPoint, fit_table, load_capacity_kg};
        let rows: Vec<LoadPoint> = table1()
            .iter()
            .map(|r| LoadPoint {
                height_m: r.height_m,
                pressure_pa: r.pressure_pa,
                load_n: r.load_kg * identify::model::G_M_S2,
            })
            .collect();
        let fit = fit_table(&rows, 3).unwrap();
        assert_eq!(fit.flagged_rows, vec![10], "{:?}", fit.relative_residuals);
        for (i, r) in table1().iter().enumerate() {
            if i == 10 {
                continue;
            }
            let cap = load_capacity_kg(|h| fit.area.eval(h), &[r.height_m], &[r.pressure_pa])[0][0];
            assert!((cap / r.load_kg - 1.0).abs() < 0.1, "{r:?}: {cap:.0} kg");
        }
    }
}
