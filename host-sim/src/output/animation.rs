//! A self-contained HTML animation of a run: side (x-z) and front (y-z) stick figures of the body
//! origins joined parent to child, the feet's final corners, play/pause and a time slider. No
//! external resources: it opens offline in any browser. `animation.html#t=1.3` opens paused on
//! the frame nearest 1.3 s (a link to a moment of the run; the headless-browser test uses it).

use crate::output::log::Log;

/// The HTML text.
pub fn html(log: &Log) -> String {
    let frames: Vec<String> = log
        .skeleton
        .iter()
        .map(|(t, pts)| {
            let p: Vec<String> = pts
                .iter()
                .map(|p| format!("[{:.4},{:.4},{:.4}]", p[0], p[1], p[2]))
                .collect();
            format!("[{t:.4},[{}]]", p.join(","))
        })
        .collect();
    let parents: Vec<String> = log
        .parents
        .iter()
        .map(|p| {
            if *p == usize::MAX {
                "-1".into()
            } else {
                p.to_string()
            }
        })
        .collect();
    let feet: Vec<String> = log
        .footprints
        .iter()
        .map(|p| format!("[{:.4},{:.4}]", p[0], p[1]))
        .collect();
    TEMPLATE
        .replace("__FRAMES__", &frames.join(","))
        .replace("__PARENTS__", &parents.join(","))
        .replace("__FEET__", &feet.join(","))
}

const TEMPLATE: &str = r#"<!doctype html>
<html><head><meta charset="utf-8"><title>host-sim run</title>
<style>body{font-family:sans-serif;margin:16px}canvas{border:1px solid #ccc;margin-right:8px}</style>
</head><body>
<h3>host-sim run: side view (x-z) and front view (y-z)</h3>
<canvas id="side" width="420" height="480"></canvas><canvas id="front" width="420" height="480"></canvas>
<div><button id="play">pause</button> <input id="slider" type="range" min="0" value="0" style="width:600px"> <span id="time"></span></div>
<script>
const frames=[__FRAMES__];
const parents=[__PARENTS__];
const feet=[__FEET__];
const slider=document.getElementById('slider');
slider.max=frames.length-1;
let playing=true, i=0;
function draw(c, k, ax){
  const g=c.getContext('2d'); g.clearRect(0,0,c.width,c.height);
  const pts=frames[k][1]; const s=220, ox=c.width/2, oy=c.height-30;
  const cx=pts[0][ax];
  const X=p=>ox+(p[ax]-cx)*s, Y=p=>oy-p[2]*s;
  g.strokeStyle='#999'; g.beginPath(); g.moveTo(0,oy); g.lineTo(c.width,oy); g.stroke();
  g.fillStyle='#c33'; for(const f of feet){ g.fillRect(ox+(f[ax]-cx)*s-2, oy-2, 4, 4); }
  g.strokeStyle='#2255cc'; g.lineWidth=3;
  for(let b=0;b<pts.length;b++){ const p=parents[b]; if(p<0) continue;
    g.beginPath(); g.moveTo(X(pts[p]),Y(pts[p])); g.lineTo(X(pts[b]),Y(pts[b])); g.stroke(); }
  g.fillStyle='#000'; for(const p of pts){ g.beginPath(); g.arc(X(p),Y(p),3,0,6.3); g.fill(); }
}
function show(k){ draw(document.getElementById('side'),k,0); draw(document.getElementById('front'),k,1);
  document.getElementById('time').textContent='t = '+frames[k][0].toFixed(2)+' s'; slider.value=k; }
document.getElementById('play').onclick=()=>{playing=!playing; document.getElementById('play').textContent=playing?'pause':'play';};
slider.oninput=()=>{i=+slider.value; show(i);};
setInterval(()=>{ if(playing&&frames.length){ i=(i+1)%frames.length; show(i);} }, 20);
const at=/^#t=([0-9]+(?:\.[0-9]*)?)$/.exec(location.hash);
if(frames.length&&at){ const t=+at[1]; let k=0;
  for(let j=1;j<frames.length;j++){ if(Math.abs(frames[j][0]-t)<Math.abs(frames[k][0]-t)) k=j; }
  playing=false; document.getElementById('play').textContent='play'; i=k; show(k);
} else if(frames.length) show(0);
</script></body></html>
"#;
