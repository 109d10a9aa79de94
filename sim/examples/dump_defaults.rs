//! Prints the explicit TOML of the library defaults (used to write the scenario files).
fn main() {
    let mut t = toml::Table::new();
    t.insert(
        "ait2fls5".into(),
        toml::Value::try_from(sbw_controller::ait2fls::Ait2flsConfig::section5()).unwrap(),
    );
    t.insert(
        "ait2fls6".into(),
        toml::Value::try_from(sbw_controller::ait2fls::Ait2flsConfig::section6()).unwrap(),
    );
    t.insert(
        "nastsm".into(),
        toml::Value::try_from(sbw_controller::nastsm::NastsmConfig::default()).unwrap(),
    );
    t.insert(
        "pid".into(),
        toml::Value::try_from(sbw_controller::pid::PidConfig::default()).unwrap(),
    );
    t.insert(
        "plant".into(),
        toml::Value::try_from(sbw_plant::PlantConfig::default()).unwrap(),
    );
    t.insert(
        "kalman".into(),
        toml::Value::try_from(sbw_controller::kalman::MeasurementFilterConfig::Kalman(
            Default::default(),
        ))
        .unwrap(),
    );
    println!("{}", toml::to_string(&t).unwrap());
}
