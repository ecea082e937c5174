//! The configuration files' parameter tables: the docs page is what they print, every key of
//! plant.toml is one table row, and a value outside its row's range is rejected by its key.

use host_sim::config::{PLANT_TOML, PlantConfig};

#[test]
fn docs_parameters_page_is_what_the_tables_print() {
    let page = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../docs/parameters.md"
    ))
    .unwrap();
    let printed = host_sim::model_info::parameters_markdown().unwrap();
    assert!(
        page.trim_end() == printed.trim_end(),
        "docs/parameters.md is stale: run `cargo run --release -p host-sim -- model --parameters \
         > docs/parameters.md`"
    );
}

#[test]
fn every_plant_key_is_one_table_row() {
    let cfg = PlantConfig::checked_in().unwrap();
    let mut rows: Vec<String> = cfg.params().iter().map(|r| r.key.to_string()).collect();
    // Every key but the two free-form maps (corner names, joint names; checked by `validate`).
    let keys = codegen::params::leaf_keys(
        &toml::from_str(PLANT_TOML).unwrap(),
        &["feet.corners", "nominal_pose"],
    );
    rows.sort();
    assert_eq!(rows, keys);
}

/// The error of the checked-in plant.toml with `from` replaced by `to`.
fn rejected(from: &str, to: &str) -> String {
    assert!(PLANT_TOML.contains(from), "{from}");
    match PlantConfig::from_toml(&PLANT_TOML.replace(from, to)) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("{from} → {to} was accepted"),
    }
}

#[test]
fn out_of_range_plant_values_name_their_key() {
    for (from, to, key) in [
        (
            "normal_stiffness_npm = 2.0e6",
            "normal_stiffness_npm = -2.0e6",
            "contact.normal_stiffness_npm",
        ),
        ("friction = 0.9", "friction = nan", "contact.friction"),
        // The return pressure's bound is the supply's value.
        (
            "return_pa = 0.3e6",
            "return_pa = 30.0e6",
            "hydraulics.return_pa",
        ),
        ("valve_hz = 250.0", "valve_hz = 0.0", "hydraulics.valve_hz"),
        (
            "load_noise_n = 5.0",
            "load_noise_n = -5.0",
            "sensors.load_noise_n",
        ),
        (
            "command_delay_s = 2.0e-4",
            "command_delay_s = 1.0",
            "hal.command_delay_s",
        ),
        (
            "ft_sensor_origin = [0.02, 0.0, -0.08]",
            "ft_sensor_origin = [0.02, inf, -0.08]",
            "feet.ft_sensor_origin[1]",
        ),
        ("link = \"pelvis\"", "link = \"\"", "imu.link"),
        (
            "front_left = [0.135, 0.06, -0.08]",
            "front_left = [0.135, 0.06, -8.0]",
            "feet.corners.front_left[2]",
        ),
        ("l_knee = 1.0", "l_knee = nan", "nominal_pose.l_knee"),
    ] {
        let e = rejected(from, to);
        assert!(e.contains(&format!("`{key}`")), "{from} → {to}: {e}");
    }
    // Three corners still make a sole; two do not.
    let three = PLANT_TOML.replace("back_right = [-0.095, -0.06, -0.08]\n", "");
    assert!(PlantConfig::from_toml(&three).is_ok());
    let two = three.replace("back_left = [-0.095, 0.06, -0.08]\n", "");
    let e = PlantConfig::from_toml(&two).unwrap_err().to_string();
    assert!(e.contains("`feet.corners`"), "{e}");
}
