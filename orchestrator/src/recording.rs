//! `run.mcap`: every recorded tick of a run as an [MCAP](https://mcap.dev) file, so that any
//! signal can be plotted in Foxglove (open the file, add a Plot panel, type e.g.
//! `/uav1/controller.chi[0]`).
//!
//! One channel per service the orchestrator subscribes to, each with message encoding `json`
//! and a JSON Schema (schema encoding `jsonschema`) per message type:
//!
//! | topic | schema | fields |
//! |---|---|---|
//! | `/reference` | `quadswarm.Reference` | `n`, `n_dot`, `n_ddot`, `psi0`, `psi0_dot` |
//! | `/uav<i>/state` | `quadswarm.PlantState` | `position`, `velocity`, `attitude`, `body_rates`, `rotor_speeds`, `saturated_ticks` |
//! | `/uav<i>/command` | `quadswarm.Command` | `thrust`, `torque` |
//! | `/uav<i>/controller` | `quadswarm.ControllerTelemetry` | every field of [`ControllerTelemetry`]: `chi`, `eta`, `accel_command`, `attitude_reference`, `eps`, `rho` and the adaptive estimates `mu_h`, `mu_v`, `theta_hat`, `mu_m`, `mu_n`, `phi_hat` |
//!
//! `i` is the paper's 1-based UAV id, as in `timeseries.csv`. Every message also carries
//! `tick` and `t` (s), and the per-UAV ones `uav`. Field names are the Rust field names,
//! vectors are JSON arrays, numbers are written in shortest round-trip form. Log and publish
//! times are the simulated time in nanoseconds, `round(tick * dt * 1e9)`; the file starts at
//! time 0 (Foxglove shows it as 1970-01-01). The kept ticks are those of `timeseries.csv`
//! (every `output.every`-th).
//!
//! Not recorded: the agents' shared data (`SharedData`), which the orchestrator does not
//! subscribe to, the formation error `h_i - F_i - n` (derived by the monitor; it is in
//! `timeseries.csv`), and controller state that is not in `ControllerTelemetry` (the
//! leader-velocity estimate and the disturbance observers of the remedies).
//!
//! The file is chunked (zstd level 1; about 35 MB for the 120 s paper5 run) with message and
//! chunk indexes and a summary, so Foxglove can seek in it; a metadata record `quadswarm` holds
//! the scenario name, `dt`, `every` and the number of UAVs.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use anyhow::{Context, Result};
use mcap::records::{MessageHeader, Metadata};
use quadswarm::Scenario;
use quadswarm::messages::{Command, ControllerTelemetry, PlantState, Reference};
use serde::Serialize;
use serde_json::{Map, Value, json};

use crate::frame::SwarmFrame;

/// The file name inside the output folder.
pub const FILE_NAME: &str = "run.mcap";

/// Message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "json";

/// Schema encoding of every schema.
pub const SCHEMA_ENCODING: &str = "jsonschema";

/// Writes `run.mcap` tick by tick.
pub struct McapRecorder {
    writer: mcap::Writer<BufWriter<File>>,
    every: u64,
    dt: f64,
    reference: u16,
    uavs: Vec<UavChannels>,
    /// Serialisation buffer, reused for every message.
    buf: Vec<u8>,
    /// Per-channel sequence number: every channel gets one message per recorded tick.
    sequence: u32,
}

/// Channel ids of one UAV.
struct UavChannels {
    state: u16,
    command: u16,
    controller: u16,
}

impl McapRecorder {
    /// Creates `<dir>/run.mcap` (and `dir`), with its schemas and channels. Ticks are kept
    /// every `scenario.spec.output.every` ticks, the same decimation as `timeseries.csv`.
    pub fn create(dir: &Path, scenario: &Scenario) -> Result<Self> {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the output folder {}", dir.display()))?;
        let path = dir.join(FILE_NAME);
        let file =
            File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
        // zstd level 1 in the calling thread: on paper5 (12 000 kept ticks, 101 MB of JSON)
        // level 1 was both faster and smaller than the default level 3 (35 MB vs 39 MB), and a
        // worker thread gained nothing on a 2-vCPU machine. No worker also means the bytes do
        // not depend on the machine's CPU count (the crate's default).
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(1)
            .compression_threads(0)
            .create(BufWriter::with_capacity(1 << 20, file))
            .with_context(|| format!("cannot write {}", path.display()))?;

        // Before the first schema: metadata records end the current chunk.
        writer.write_metadata(&Metadata {
            name: "quadswarm".into(),
            metadata: BTreeMap::from([
                ("scenario".into(), scenario.spec.name.clone()),
                ("dt".into(), scenario.dt().to_string()),
                ("every".into(), scenario.spec.output.every.to_string()),
                ("uavs".into(), scenario.uavs().to_string()),
            ]),
        })?;

        let no_metadata = BTreeMap::new();
        let channel = |writer: &mut mcap::Writer<_>, schema: u16, topic: &str| {
            writer
                .add_channel(schema, topic, MESSAGE_ENCODING, &no_metadata)
                .with_context(|| format!("cannot add the channel {topic}"))
        };
        let mut schema = |s: SchemaDef| -> Result<u16> {
            let data = serde_json::to_vec_pretty(&s.json())?;
            writer
                .add_schema(s.name, SCHEMA_ENCODING, &data)
                .with_context(|| format!("cannot add the schema {}", s.name))
        };
        let reference_schema = schema(REFERENCE)?;
        let state_schema = schema(STATE)?;
        let command_schema = schema(COMMAND)?;
        let controller_schema = schema(CONTROLLER)?;

        let reference = channel(&mut writer, reference_schema, "/reference")?;
        let mut uavs = Vec::with_capacity(scenario.uavs());
        for i in 1..=scenario.uavs() {
            uavs.push(UavChannels {
                state: channel(&mut writer, state_schema, &format!("/uav{i}/state"))?,
                command: channel(&mut writer, command_schema, &format!("/uav{i}/command"))?,
                controller: channel(
                    &mut writer,
                    controller_schema,
                    &format!("/uav{i}/controller"),
                )?,
            });
        }
        Ok(Self {
            writer,
            every: scenario.spec.output.every,
            dt: scenario.dt(),
            reference,
            uavs,
            buf: Vec::with_capacity(4096),
            sequence: 0,
        })
    }

    /// Log time of `tick` in nanoseconds of simulated time.
    pub fn log_time(&self, tick: u64) -> u64 {
        (tick as f64 * self.dt * 1e9).round() as u64
    }

    /// Records the frame if it is one of the kept ticks.
    pub fn record(&mut self, frame: &SwarmFrame) -> Result<()> {
        if !frame.tick.is_multiple_of(self.every) {
            return Ok(());
        }
        let time = self.log_time(frame.tick);
        let (tick, t) = (frame.tick, frame.t);
        let Reference {
            tick: _,
            n,
            n_dot,
            n_ddot,
            psi0,
            psi0_dot,
        } = frame.reference;
        self.write(
            self.reference,
            time,
            &ReferenceMsg {
                tick,
                t,
                n,
                n_dot,
                n_ddot,
                psi0: *psi0,
                psi0_dot: *psi0_dot,
            },
        )?;
        for (i, ids) in self.uavs.iter().enumerate() {
            let PlantState {
                tick: _,
                uav,
                saturated_ticks,
                position,
                velocity,
                attitude,
                body_rates,
                rotor_speeds,
            } = &frame.states[i];
            let msg = StateMsg {
                tick,
                t,
                uav: *uav,
                position,
                velocity,
                attitude,
                body_rates,
                rotor_speeds,
                saturated_ticks: *saturated_ticks,
            };
            write_message(
                &mut self.writer,
                &mut self.buf,
                ids.state,
                self.sequence,
                time,
                &msg,
            )?;

            let Command {
                tick: _,
                uav,
                _pad: _,
                thrust,
                torque,
            } = &frame.commands[i];
            let msg = CommandMsg {
                tick,
                t,
                uav: *uav,
                thrust: *thrust,
                torque,
            };
            write_message(
                &mut self.writer,
                &mut self.buf,
                ids.command,
                self.sequence,
                time,
                &msg,
            )?;

            let ControllerTelemetry {
                tick: _,
                uav,
                _pad: _,
                chi,
                eta,
                accel_command,
                attitude_reference,
                eps,
                rho,
                mu_h,
                mu_v,
                theta_hat,
                mu_m,
                mu_n,
                phi_hat,
            } = &frame.telemetry[i];
            let msg = ControllerMsg {
                tick,
                t,
                uav: *uav,
                chi,
                eta,
                accel_command,
                attitude_reference,
                eps,
                rho,
                mu_h,
                mu_v,
                theta_hat,
                mu_m,
                mu_n,
                phi_hat,
            };
            write_message(
                &mut self.writer,
                &mut self.buf,
                ids.controller,
                self.sequence,
                time,
                &msg,
            )?;
        }
        self.sequence = self.sequence.wrapping_add(1);
        Ok(())
    }

    fn write<M: Serialize>(&mut self, channel: u16, time: u64, msg: &M) -> Result<()> {
        write_message(
            &mut self.writer,
            &mut self.buf,
            channel,
            self.sequence,
            time,
            msg,
        )
    }

    /// Writes the last chunk, the indexes and the summary, and flushes the file.
    pub fn finish(mut self) -> Result<()> {
        self.writer.finish().context("cannot finish run.mcap")?;
        self.writer
            .into_inner()
            .into_inner()
            .map_err(|e| e.into_error())
            .context("cannot write run.mcap")?;
        Ok(())
    }
}

fn write_message<M: Serialize>(
    writer: &mut mcap::Writer<BufWriter<File>>,
    buf: &mut Vec<u8>,
    channel_id: u16,
    sequence: u32,
    time: u64,
    msg: &M,
) -> Result<()> {
    buf.clear();
    serde_json::to_writer(&mut *buf, msg)?;
    writer.write_to_known_channel(
        &MessageHeader {
            channel_id,
            sequence,
            log_time: time,
            publish_time: time,
        },
        buf,
    )?;
    Ok(())
}

#[derive(Serialize)]
struct ReferenceMsg<'a> {
    tick: u64,
    t: f64,
    n: &'a [f64; 3],
    n_dot: &'a [f64; 3],
    n_ddot: &'a [f64; 3],
    psi0: f64,
    psi0_dot: f64,
}

#[derive(Serialize)]
struct StateMsg<'a> {
    tick: u64,
    t: f64,
    uav: u32,
    position: &'a [f64; 3],
    velocity: &'a [f64; 3],
    attitude: &'a [f64; 3],
    body_rates: &'a [f64; 3],
    rotor_speeds: &'a [f64; 4],
    saturated_ticks: u32,
}

#[derive(Serialize)]
struct CommandMsg<'a> {
    tick: u64,
    t: f64,
    uav: u32,
    thrust: f64,
    torque: &'a [f64; 3],
}

#[derive(Serialize)]
struct ControllerMsg<'a> {
    tick: u64,
    t: f64,
    uav: u32,
    chi: &'a [f64; 3],
    eta: &'a [f64; 3],
    accel_command: &'a [f64; 3],
    attitude_reference: &'a [f64; 3],
    eps: &'a [f64; 3],
    rho: &'a [f64; 3],
    mu_h: &'a [f64; 3],
    mu_v: &'a [f64; 3],
    theta_hat: &'a [f64; 3],
    mu_m: &'a [f64; 3],
    mu_n: &'a [f64; 3],
    phi_hat: &'a [f64; 8],
}

/// The JSON type of a field.
#[derive(Clone, Copy)]
enum Kind {
    Integer,
    Number,
    /// An array of exactly this many numbers.
    Vector(usize),
}

/// A message type's JSON Schema: its name and its fields in message order.
struct SchemaDef {
    name: &'static str,
    description: &'static str,
    fields: &'static [(&'static str, Kind, &'static str)],
}

const TICK: (&str, Kind, &str) = ("tick", Kind::Integer, "tick k");
const T: (&str, Kind, &str) = ("t", Kind::Number, "simulated time t_k = k dt (s)");
const UAV: (&str, Kind, &str) = ("uav", Kind::Integer, "UAV id i (1-based)");

const REFERENCE: SchemaDef = SchemaDef {
    name: "quadswarm.Reference",
    description: "The virtual leader's reference at tick k: desired trajectory n(t) and desired yaw",
    fields: &[
        TICK,
        T,
        (
            "n",
            Kind::Vector(3),
            "desired trajectory n (m), earth frame",
        ),
        ("n_dot", Kind::Vector(3), "n' (m/s)"),
        ("n_ddot", Kind::Vector(3), "n'' (m/s^2)"),
        ("psi0", Kind::Number, "desired yaw psi_0 (rad)"),
        ("psi0_dot", Kind::Number, "psi_0' (rad/s)"),
    ],
};

const STATE: SchemaDef = SchemaDef {
    name: "quadswarm.PlantState",
    description: "What vehicle i reports at tick k: its measured state and the rotor speeds it applied over the previous step",
    fields: &[
        TICK,
        T,
        UAV,
        ("position", Kind::Vector(3), "position h_i (m), earth frame"),
        (
            "velocity",
            Kind::Vector(3),
            "velocity v_i (m/s), earth frame",
        ),
        (
            "attitude",
            Kind::Vector(3),
            "Euler angles [phi, theta, psi] (rad), not wrapped",
        ),
        (
            "body_rates",
            Kind::Vector(3),
            "body rates [p, q, r] (rad/s)",
        ),
        (
            "rotor_speeds",
            Kind::Vector(4),
            "rotor speeds W_1..W_4 (rad/s) applied over the step that ended at this tick",
        ),
        (
            "saturated_ticks",
            Kind::Integer,
            "number of ticks so far in which at least one rotor hit its speed limit",
        ),
    ],
};

const COMMAND: SchemaDef = SchemaDef {
    name: "quadswarm.Command",
    description: "Agent i's command to its own vehicle for tick k: (U_s, U_p, U_q, U_r)",
    fields: &[
        TICK,
        T,
        UAV,
        ("thrust", Kind::Number, "specific thrust U_s (m/s^2)"),
        (
            "torque",
            Kind::Vector(3),
            "angular accelerations [U_p, U_q, U_r] (rad/s^2)",
        ),
    ],
};

const CONTROLLER: SchemaDef = SchemaDef {
    name: "quadswarm.ControllerTelemetry",
    description: "Controller internals of agent i at tick k",
    fields: &[
        TICK,
        T,
        UAV,
        ("chi", Kind::Vector(3), "formation error chi_i (8)"),
        ("eta", Kind::Vector(3), "velocity error eta_i (9)"),
        (
            "accel_command",
            Kind::Vector(3),
            "commanded acceleration u_i (16), after any limit",
        ),
        (
            "attitude_reference",
            Kind::Vector(3),
            "desired attitude [phi_i0, theta_i0, psi_i0] (22), (31)",
        ),
        ("eps", Kind::Vector(3), "attitude error eps_i (32)"),
        ("rho", Kind::Vector(3), "body-rate error rho_i (33)"),
        (
            "mu_h",
            Kind::Vector(3),
            "adaptive robust gain mu_h (position loop)",
        ),
        (
            "mu_v",
            Kind::Vector(3),
            "adaptive robust gain mu_v (velocity loop)",
        ),
        (
            "theta_hat",
            Kind::Vector(3),
            "adaptive estimate Thetahat (velocity-proportional term, drag)",
        ),
        (
            "mu_m",
            Kind::Vector(3),
            "adaptive robust gain mu_m (attitude loop)",
        ),
        (
            "mu_n",
            Kind::Vector(3),
            "adaptive robust gain mu_n (body-rate loop)",
        ),
        (
            "phi_hat",
            Kind::Vector(8),
            "adaptive estimates Phihat_1 (3), Phihat_2 (3), Phihat_3 (2)",
        ),
    ],
};

impl SchemaDef {
    fn json(&self) -> Value {
        let mut properties = Map::new();
        for &(name, kind, description) in self.fields {
            let p = match kind {
                Kind::Integer => json!({ "type": "integer", "description": description }),
                Kind::Number => json!({ "type": "number", "description": description }),
                Kind::Vector(n) => json!({
                    "type": "array",
                    "description": description,
                    "items": { "type": "number" },
                    "minItems": n,
                    "maxItems": n,
                }),
            };
            properties.insert(name.into(), p);
        }
        let required: Vec<&str> = self.fields.iter().map(|f| f.0).collect();
        json!({
            "$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": self.name,
            "description": self.description,
            "type": "object",
            "properties": properties,
            "required": required,
            "additionalProperties": false,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The schemas list exactly the fields the messages carry, in the same order.
    #[test]
    fn schemas_match_messages() {
        let (r, s, c, k) = (
            Reference::default(),
            PlantState::default(),
            Command::default(),
            ControllerTelemetry::default(),
        );
        let msgs: [(SchemaDef, Value); 4] = [
            (
                REFERENCE,
                serde_json::to_value(ReferenceMsg {
                    tick: 0,
                    t: 0.0,
                    n: &r.n,
                    n_dot: &r.n_dot,
                    n_ddot: &r.n_ddot,
                    psi0: 0.0,
                    psi0_dot: 0.0,
                })
                .unwrap(),
            ),
            (
                STATE,
                serde_json::to_value(StateMsg {
                    tick: 0,
                    t: 0.0,
                    uav: 1,
                    position: &s.position,
                    velocity: &s.velocity,
                    attitude: &s.attitude,
                    body_rates: &s.body_rates,
                    rotor_speeds: &s.rotor_speeds,
                    saturated_ticks: 0,
                })
                .unwrap(),
            ),
            (
                COMMAND,
                serde_json::to_value(CommandMsg {
                    tick: 0,
                    t: 0.0,
                    uav: 1,
                    thrust: 0.0,
                    torque: &c.torque,
                })
                .unwrap(),
            ),
            (
                CONTROLLER,
                serde_json::to_value(ControllerMsg {
                    tick: 0,
                    t: 0.0,
                    uav: 1,
                    chi: &k.chi,
                    eta: &k.eta,
                    accel_command: &k.accel_command,
                    attitude_reference: &k.attitude_reference,
                    eps: &k.eps,
                    rho: &k.rho,
                    mu_h: &k.mu_h,
                    mu_v: &k.mu_v,
                    theta_hat: &k.theta_hat,
                    mu_m: &k.mu_m,
                    mu_n: &k.mu_n,
                    phi_hat: &k.phi_hat,
                })
                .unwrap(),
            ),
        ];
        for (def, msg) in msgs {
            let obj = msg.as_object().unwrap();
            let keys: Vec<&str> = obj.keys().map(String::as_str).collect();
            let mut fields: Vec<&str> = def.fields.iter().map(|f| f.0).collect();
            fields.sort_unstable();
            let mut sorted = keys.clone();
            sorted.sort_unstable();
            assert_eq!(sorted, fields, "{}", def.name);
            for &(name, kind, _) in def.fields {
                let v = &obj[name];
                match kind {
                    Kind::Integer => assert!(v.is_u64(), "{}.{name}", def.name),
                    Kind::Number => assert!(v.is_number(), "{}.{name}", def.name),
                    Kind::Vector(n) => {
                        assert_eq!(v.as_array().unwrap().len(), n, "{}.{name}", def.name)
                    }
                }
            }
        }
    }
}
