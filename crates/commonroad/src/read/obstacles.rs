//! Obstacles, shapes and exact states: 2018b `<obstacle>` with a `<role>`, 2020a `staticObstacle`,
//! `dynamicObstacle` and `environmentObstacle`. Occupancy sets and interval states (set-based
//! predictions) are [`crate::Error::Unsupported`].

use roxmltree::Node;

use super::Reader;
use crate::error::Result;
use crate::model::{DynamicObstacle, EnvironmentObstacle, ObstacleType, Scenario, Shape, State, StaticObstacle};
use crate::xml::{child, children, elements};

/// The three shape element names.
pub(super) const SHAPE_NAMES: [&str; 3] = ["rectangle", "circle", "polygon"];

impl<'a, 'input> Reader<'a, 'input> {
    /// One `rectangle`, `circle` or `polygon` element.
    pub(super) fn read_single_shape(&self, node: Node<'_, 'input>) -> Result<Shape> {
        let doc = &self.doc;
        let center = |node: Node<'_, 'input>| -> Result<[f64; 2]> {
            child(node, "center").map_or(Ok([0.0, 0.0]), |center| doc.point(center))
        };
        match node.tag_name().name() {
            "rectangle" => Ok(Shape::Rectangle {
                length_m: doc.child_positive(node, "length")?,
                width_m: doc.child_positive(node, "width")?,
                center_m: center(node)?,
                orientation_rad: child(node, "orientation").map_or(Ok(0.0), |o| doc.number(o))?,
            }),
            "circle" => Ok(Shape::Circle { radius_m: doc.child_positive(node, "radius")?, center_m: center(node)? }),
            "polygon" => {
                let vertices_m = doc.points(node)?;
                if vertices_m.len() < 3 {
                    return Err(
                        doc.invalid(node, format!("a polygon needs 3 points or more, not {}", vertices_m.len()))
                    );
                }
                Ok(Shape::Polygon { vertices_m })
            }
            other => Err(doc.unsupported(node, format!("<{other}> as a shape; expected rectangle, circle or polygon"))),
        }
    }

    /// All shapes among an element's children (a goal position's area).
    pub(super) fn read_shapes(&self, node: Node<'_, 'input>) -> Result<Vec<Shape>> {
        elements(node)
            .filter(|element| SHAPE_NAMES.contains(&element.tag_name().name()))
            .map(|element| self.read_single_shape(element))
            .collect()
    }

    /// An obstacle's `<shape>`: exactly one shape (a group of shapes is not represented).
    fn read_obstacle_shape(&self, obstacle: Node<'_, 'input>) -> Result<Shape> {
        let shape_node = self.doc.require(obstacle, "shape")?;
        let mut shapes = elements(shape_node);
        let first = shapes.next().ok_or_else(|| self.doc.missing(shape_node, "a rectangle, circle or polygon"))?;
        if shapes.next().is_some() {
            return Err(self.doc.unsupported(shape_node, "an obstacle shape made of several shapes"));
        }
        self.read_single_shape(first)
    }

    fn read_obstacle_type(&self, obstacle: Node<'_, 'input>) -> Result<ObstacleType> {
        let type_node = self.doc.require(obstacle, "type")?;
        let text = type_node.text().unwrap_or("").trim();
        ObstacleType::from_name(text)
            .ok_or_else(|| self.doc.invalid(type_node, format!("unknown obstacle type {text:?}")))
    }

    /// An exact state (`initialState` or a trajectory `state`).
    pub(super) fn read_state(&self, node: Node<'_, 'input>) -> Result<State> {
        let doc = &self.doc;
        let position = doc.require(node, "position")?;
        let position_m = match child(position, "point") {
            Some(point) => doc.point(point)?,
            None if elements(position).next().is_some() => {
                return Err(doc.unsupported(position, "a position set where a point is needed (set-based content)"));
            }
            None => return Err(doc.missing(position, "element <point>")),
        };
        Ok(State {
            time_step: doc.exact_time(doc.require(node, "time")?)?,
            position_m,
            orientation_rad: doc.child_exact(node, "orientation")?,
            velocity_mps: doc.optional_exact(node, "velocity")?,
            acceleration_mps2: doc.optional_exact(node, "acceleration")?,
            yaw_rate_radps: doc.optional_exact(node, "yawRate")?,
            slip_angle_rad: doc.optional_exact(node, "slipAngle")?,
        })
    }

    /// The trajectory after `initial`: consecutive time steps, the first right after the initial one.
    fn read_trajectory(&self, obstacle: Node<'_, 'input>, initial: &State) -> Result<Vec<State>> {
        if let Some(occupancy) = child(obstacle, "occupancySet") {
            return Err(self.doc.unsupported(occupancy, "occupancy sets (set-based prediction)"));
        }
        let Some(trajectory) = child(obstacle, "trajectory") else {
            return Ok(Vec::new());
        };
        let mut states: Vec<State> = Vec::new();
        for state_node in children(trajectory, "state") {
            let state = self.read_state(state_node)?;
            let previous = states.last().map_or(initial.time_step, |last| last.time_step);
            if previous.checked_add(1) != Some(state.time_step) {
                return Err(self.doc.invalid(
                    state_node,
                    format!(
                        "time step {} follows {previous}: a trajectory's time steps are consecutive, \
                         from the initial state's on",
                        state.time_step
                    ),
                ));
            }
            states.push(state);
        }
        Ok(states)
    }

    pub(super) fn read_static_obstacle(&self, node: Node<'_, 'input>) -> Result<StaticObstacle> {
        Ok(StaticObstacle {
            id: self.doc.id_attribute(node, "id")?,
            obstacle_type: self.read_obstacle_type(node)?,
            shape: self.read_obstacle_shape(node)?,
            initial_state: self.read_state(self.doc.require(node, "initialState")?)?,
            source_line: self.doc.line(node),
        })
    }

    pub(super) fn read_dynamic_obstacle(&self, node: Node<'_, 'input>) -> Result<DynamicObstacle> {
        let initial_state = self.read_state(self.doc.require(node, "initialState")?)?;
        Ok(DynamicObstacle {
            id: self.doc.id_attribute(node, "id")?,
            obstacle_type: self.read_obstacle_type(node)?,
            shape: self.read_obstacle_shape(node)?,
            trajectory: self.read_trajectory(node, &initial_state)?,
            initial_state,
            source_line: self.doc.line(node),
        })
    }

    pub(super) fn read_environment_obstacle(&self, node: Node<'_, 'input>) -> Result<EnvironmentObstacle> {
        Ok(EnvironmentObstacle {
            id: self.doc.id_attribute(node, "id")?,
            obstacle_type: self.read_obstacle_type(node)?,
            shape: self.read_obstacle_shape(node)?,
            source_line: self.doc.line(node),
        })
    }

    /// A 2018b `<obstacle>`: its `<role>` says static or dynamic.
    pub(super) fn read_obstacle_2018b(&self, node: Node<'_, 'input>, scenario: &mut Scenario) -> Result<()> {
        let role = self.doc.require(node, "role")?;
        match role.text().unwrap_or("").trim() {
            "static" => scenario.static_obstacles.push(self.read_static_obstacle(node)?),
            "dynamic" => scenario.dynamic_obstacles.push(self.read_dynamic_obstacle(node)?),
            other => {
                return Err(self.doc.invalid(role, format!("role {other:?}, expected \"static\" or \"dynamic\"")));
            }
        }
        Ok(())
    }
}
