//! The known map of a discovery run as `foxglove.Grid` messages on `/map/known` (one `int8`
//! cell each, ROS occupancy values, so Foxglove's "map" colour mode draws it).

use super::{Recorder, TIME_SCHEMA, Topic, push_base64, push_pose, push_time};
use crate::json_text::push_fixed;
use crate::known_map::KnownMap;

/// The `foxglove.Grid` JSON schema.
pub(super) fn grid_schema() -> String {
    let pose = super::pose_schema();
    format!(
        r#"{{"title":"foxglove.Grid","type":"object","properties":{{"timestamp":{TIME_SCHEMA},"frame_id":{{"type":"string"}},"pose":{pose},"column_count":{{"type":"integer","minimum":0}},"cell_size":{{"type":"object","properties":{{"x":{{"type":"number"}},"y":{{"type":"number"}}}}}},"row_stride":{{"type":"integer","minimum":0}},"cell_stride":{{"type":"integer","minimum":0}},"fields":{{"type":"array","items":{{"type":"object","properties":{{"name":{{"type":"string"}},"offset":{{"type":"integer","minimum":0}},"type":{{"type":"integer"}}}}}}}},"data":{{"type":"string","contentEncoding":"base64"}}}}}}"#
    )
}

impl Recorder {
    /// Writes one snapshot of the known map.
    pub fn record_known_map(&mut self, map: &KnownMap) -> Result<(), mcap::McapError> {
        let out = &mut self.buffer;
        out.clear();
        out.push_str(r#"{"timestamp":"#);
        push_time(out, map.stamp);
        out.push_str(r#","frame_id":"map","pose":"#);
        push_pose(out, map.origin.x, map.origin.y, 0.0);
        out.push_str(r#","column_count":"#);
        push_fixed(out, map.columns as f64, 0);
        out.push_str(r#","cell_size":{"x":"#);
        push_fixed(out, map.cell_size_m, 4);
        out.push_str(r#","y":"#);
        push_fixed(out, map.cell_size_m, 4);
        out.push_str(r#"},"row_stride":"#);
        push_fixed(out, map.columns as f64, 0);
        // foxglove NumericType INT8 = 2.
        out.push_str(r#","cell_stride":1,"fields":[{"name":"occupancy","offset":0,"type":2}],"data":""#);
        push_base64(out, &map.bytes());
        out.push_str(r#""}"#);
        self.write_buffer(Topic::KnownMap, map.stamp)
    }
}
