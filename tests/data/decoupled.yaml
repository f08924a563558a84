name: decoupled
plant: {model: decoupled_pendulum.xml}
initial_state: [0.1, 0, 0, 0]
controller: {type: hsmc, c: [10, 1], lambdas: [0.5]}
disturbance: {enabled: false}
timing: {duration: 1}
