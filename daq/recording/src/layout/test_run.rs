//! The test-run metadata record (`bellows.test_run`): what the recorder, the simulator
//! and an import write about a test, as one typed struct.
//!
//! MCAP metadata is a map of strings. Keys this version knows are typed fields; any
//! other key (a lab's own, from `[metadata]` or `--meta`) is kept in `extra`. A known
//! key whose value does not parse as its type (`speed_kmh = "fast"`) is kept in
//! `invalid`, so the recording stays readable and the analysis that needs the value
//! can say what is wrong with it.

use std::collections::BTreeMap;

/// A value type of a test-run key.
pub trait MetaValue: Sized {
    /// Parse the stored text.
    fn parse(text: &str) -> Option<Self>;
    /// The text to store.
    fn text(&self) -> String;
}

impl MetaValue for String {
    fn parse(text: &str) -> Option<Self> {
        Some(text.to_string())
    }
    fn text(&self) -> String {
        self.clone()
    }
}

impl MetaValue for f64 {
    fn parse(text: &str) -> Option<Self> {
        text.trim().parse().ok().filter(|v: &f64| v.is_finite())
    }
    fn text(&self) -> String {
        // Rust's shortest representation reads back as the same f64.
        format!("{self}")
    }
}

impl MetaValue for u64 {
    fn parse(text: &str) -> Option<Self> {
        text.trim().parse().ok()
    }
    fn text(&self) -> String {
        self.to_string()
    }
}

impl MetaValue for u32 {
    fn parse(text: &str) -> Option<Self> {
        text.trim().parse().ok()
    }
    fn text(&self) -> String {
        self.to_string()
    }
}

/// What kind of test a recording holds (`test_kind`).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
#[serde(from = "String", into = "String")]
pub enum TestKind {
    /// A servo-hydraulic rig test of a specimen.
    Rig,
    /// A ride test of a vehicle on a road.
    Ride,
    /// A lab's own kind, kept as written.
    Other(String),
}

impl From<String> for TestKind {
    fn from(s: String) -> TestKind {
        match s.as_str() {
            "rig" => TestKind::Rig,
            "ride" => TestKind::Ride,
            _ => TestKind::Other(s),
        }
    }
}

impl From<TestKind> for String {
    fn from(k: TestKind) -> String {
        match k {
            TestKind::Rig => "rig".into(),
            TestKind::Ride => "ride".into(),
            TestKind::Other(s) => s,
        }
    }
}

impl MetaValue for TestKind {
    fn parse(text: &str) -> Option<Self> {
        Some(TestKind::from(text.to_string()))
    }
    fn text(&self) -> String {
        String::from(self.clone())
    }
}

/// A typed key of the record, for messages that name it and for generic access.
pub struct Key<T: 'static> {
    /// The key as stored.
    pub name: &'static str,
    get: fn(&TestRun) -> &Option<T>,
}

impl<T> Clone for Key<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Key<T> {}

impl<T: Clone> Key<T> {
    /// The value in `run`, if it is there and parsed.
    pub fn get(self, run: &TestRun) -> Option<T> {
        (self.get)(run).clone()
    }
}

macro_rules! test_run {
    ($($(#[$doc:meta])* $field:ident: $ty:ty,)*) => {
        /// The `bellows.test_run` metadata record, typed.
        #[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
        pub struct TestRun {
            $($(#[$doc])* #[serde(default, skip_serializing_if = "Option::is_none")] pub $field: Option<$ty>,)*
            /// Keys this version does not know, as written.
            #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
            pub extra: BTreeMap<String, String>,
            /// Known keys whose value does not parse as their type, as written.
            #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
            pub invalid: BTreeMap<String, String>,
        }

        /// The typed keys of [`TestRun`], named as stored.
        #[allow(non_upper_case_globals)]
        pub mod key {
            use super::*;
            $(
                #[doc = concat!("The `", stringify!($field), "` key.")]
                pub const $field: Key<$ty> = Key { name: stringify!($field), get: |r| &r.$field };
            )*
        }

        impl TestRun {
            /// Every key this version knows, as stored.
            pub const KEYS: &'static [&'static str] = &[$(stringify!($field),)*];

            /// Read the record's map.
            pub fn from_map(map: &BTreeMap<String, String>) -> TestRun {
                let mut run = TestRun::default();
                'keys: for (k, v) in map {
                    $(
                        if k == stringify!($field) {
                            match <$ty as MetaValue>::parse(v) {
                                Some(x) => run.$field = Some(x),
                                None => {
                                    run.invalid.insert(k.clone(), v.clone());
                                }
                            }
                            continue 'keys;
                        }
                    )*
                    run.extra.insert(k.clone(), v.clone());
                }
                run
            }

            /// The map to store: typed fields, then `extra` (a typed field wins over an
            /// `extra` key of the same name), then `invalid` as written.
            pub fn to_map(&self) -> BTreeMap<String, String> {
                let mut map = BTreeMap::new();
                for (k, v) in self.invalid.iter().chain(&self.extra) {
                    map.insert(k.clone(), v.clone());
                }
                $(
                    if let Some(v) = &self.$field {
                        map.insert(stringify!($field).to_string(), MetaValue::text(v));
                    }
                )*
                map
            }
        }
    };
}

test_run! {
    /// The rig or vehicle (`[metadata] rig`).
    rig: String,
    /// The specimen under test.
    specimen: String,
    /// Who ran the test.
    operator: String,
    /// The test's name.
    test: String,
    /// What kind of test it is.
    test_kind: TestKind,
    /// Version of the Bellows that wrote the file.
    bellows_version: String,
    /// When the recorder started, ns since the Unix epoch.
    start_time_ns: u64,
    /// Name of the attached recorder config.
    config: String,
    /// Index of the file in its run (from 1; rotation and `ctl split` add files).
    file_index: u32,
    /// The log an import was made from.
    imported_from: String,
    /// Imports of a file without absolute times (RPC III): where the start time came
    /// from (`DATE`, or the file's modification time less its length).
    time_source: String,
    /// Rig tests: the spring's initial gauge pressure, Pa.
    initial_pressure_pa: f64,
    /// Rig tests: the spring's height at zero actuator displacement, m.
    initial_height_m: f64,
    /// Rig tests: the actuator program, as JSON (`{"kind":"triangle",...}`).
    program: String,
    /// Simulated rig tests: the polytropic exponent the simulator used.
    polytropic_n: f64,
    /// Simulated tests: the seed of the simulator's random numbers.
    seed: u64,
    /// Ride tests: the vehicle speed, km/h.
    speed_kmh: f64,
    /// Ride tests: the road, as JSON (`{"kind":"random","class":"B"}`).
    road: String,
    /// Simulated random roads: the length of road generated, m.
    road_length_m: f64,
}

impl TestRun {
    /// A known key's stored text when it did not parse, for messages.
    pub fn invalid_text<T>(&self, key: Key<T>) -> Option<&str> {
        self.invalid.get(key.name).map(String::as_str)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn typed_fields_extra_and_invalid_round_trip() {
        let map: BTreeMap<String, String> = [
            ("speed_kmh", "50"),
            ("road", "{\"kind\":\"drop\",\"height_m\":0.06}"),
            ("seed", "7"),
            ("test_kind", "ride"),
            ("initial_height_m", "fast"),
            ("lab", "B2"),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
        let run = TestRun::from_map(&map);
        assert_eq!(run.speed_kmh, Some(50.0));
        assert_eq!(run.seed, Some(7));
        assert_eq!(run.test_kind, Some(TestKind::Ride));
        assert_eq!(run.initial_height_m, None);
        assert_eq!(run.invalid_text(key::initial_height_m), Some("fast"));
        assert_eq!(run.extra["lab"], "B2");
        assert_eq!(key::speed_kmh.get(&run), Some(50.0));
        assert_eq!(key::speed_kmh.name, "speed_kmh");
        assert_eq!(run.to_map(), map, "what was read is written back as it was");
        let mut r = TestRun { initial_height_m: Some(0.32), ..TestRun::default() };
        r.extra.insert("initial_height_m".into(), "shadowed".into());
        assert_eq!(r.to_map()["initial_height_m"], "0.32");
        assert!(TestRun::KEYS.contains(&"road_length_m"));
        assert_eq!(TestKind::from("durability".to_string()), TestKind::Other("durability".into()));
    }
}
